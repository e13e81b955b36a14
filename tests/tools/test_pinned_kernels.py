"""The numeric kernels that tests/conftest.py pins, in the test process and in its children
(notebook kernels, ``calib`` subprocesses): an AVX2 host's, on every x86_64 host."""

import json
import platform
import subprocess
import sys

import pytest

PROBE = """
import json, threadpoolctl
from numpy._core._multiarray_umath import __cpu_features__ as found
blas = [i["architecture"] for i in threadpoolctl.threadpool_info() if i["user_api"] == "blas"]
print(json.dumps({"avx512": [found[k] for k in ("X86_V4", "AVX512_ICL", "AVX512_SPR")],
                  "blas": blas}))
"""


@pytest.mark.skipif(platform.machine() != "x86_64", reason="pinned on x86_64 only")
def test_child_processes_compute_with_avx2_kernels():
    child = subprocess.run(
        [sys.executable, "-c", PROBE], capture_output=True, text=True, check=True
    )
    probe = json.loads(child.stdout)
    assert probe == {"avx512": [False, False, False], "blas": ["Haswell"]}
