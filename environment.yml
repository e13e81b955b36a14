# Conda environment for the workbook. The pinned versions for pip are in
# requirements.lock; this file takes the same direct dependencies from
# conda-forge and installs the package itself editable.
#   conda env create -f environment.yml && conda activate calib
name: calib
channels:
  - conda-forge
dependencies:
  - python=3.11
  - numpy=2.4
  - scipy=1.17
  - pandas=3.1
  - matplotlib=3.11
  - sympy=1.14
  - jupyterlab=4.6
  - papermill=2.7
  - ipykernel=7.4
  - nbconvert=7.18
  - pyyaml=6.0
  - scikit-learn=1.9
  - tqdm=4.70
  - threadpoolctl=3.8
  - pytest=9.2
  - ruff=0.17
  - mkdocs=1.6  # make docs
  - mkdocs-material=9.8
  - pip
  - pip:
      - rosbags==0.11.9
      - latex2mathml==3.81.1
      - plotly==7.2.0
      - playwright==1.66.0  # tests: drives the system chromium (apt-get install chromium)
      - -e .
