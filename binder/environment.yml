# binder/environment.yml: ../environment.yml for repo2docker (Binder, a JupyterHub image),
# without its `pip: -e .` entry: repo2docker (micromamba) runs an environment file's pip entries
# in the file's own folder, where `.` would be binder/. binder/postBuild installs ctlib itself.
# tests/test_image.py checks that the two files agree.
name: ctlib
channels:
  - conda-forge
dependencies:
  - python>=3.10
  # runtime
  - numpy>=1.24
  - scipy>=1.10
  - sympy>=1.12
  - matplotlib-base>=3.7  # matplotlib on PyPI; -base skips the Qt GUI
  - ipywidgets>=8.0
  - ipympl>=0.9  # live figures in the dashboards
  - control>=0.10  # python-control
  - numba>=0.59
  # test extra
  - pytest>=7.4
  - nbval>=0.11
  - ipykernel>=6.25
  - nbformat>=5.9
  - pyyaml>=6.0
  - nbconvert>=7.0  # python3 dev.py html (executed notebooks as web pages)
  - tomli>=1.1  # only needed on Python 3.10
  - playwright>=1.40  # browser tests: drives the system's Chromium (apt-get install chromium)
  - voila>=0.5
  - jupyterlab_widgets>=3.0.10,<3.0.14  # matches Voila 0.5's frontend modules (see pyproject.toml)
  # lab extra
  - jupyterlab>=4.0
  - pip
