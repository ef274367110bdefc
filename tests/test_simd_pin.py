"""fgcore pins numpy / torch / oneDNN / MKL to their AVX2 kernels before they load (``fgcore.PINNED_SIMD``)."""

import json
import os
import platform
import subprocess
import sys

import pytest

import fgcore

PROBE = (
    "import fgcore, numpy, torch, json, os; "
    "print(json.dumps({'env': {k: os.environ.get(k) for k in fgcore.PINNED_SIMD}, "
    "'numpy': numpy.__config__.CONFIG['SIMD Extensions']['found'], 'torch': torch.backends.cpu.get_cpu_capability()}))"
)

x86 = pytest.mark.skipif(platform.machine().lower() not in ("x86_64", "amd64"), reason="the pin applies on x86-64 only")


def _probe(**env) -> dict:
    clean = {k: v for k, v in os.environ.items() if k not in fgcore.PINNED_SIMD and k != "FUNCGRASP_NATIVE_SIMD"}
    out = subprocess.run([sys.executable, "-c", PROBE], env={**clean, **env}, capture_output=True, text=True, check=True)
    return json.loads(out.stdout.strip().splitlines()[-1])


@x86
def test_importing_fgcore_first_caps_numpy_and_torch_at_avx2():
    got = _probe()
    assert got["env"] == fgcore.PINNED_SIMD
    # on an AVX-512 machine these are what the pin changes; on an AVX2 machine they hold anyway
    assert "X86_V4" not in got["numpy"] and not any(f.startswith("AVX512") for f in got["numpy"])
    assert "AVX512" not in got["torch"]


@x86
def test_the_pin_leaves_a_set_variable_alone_and_can_be_turned_off():
    got = _probe(ATEN_CPU_CAPABILITY="default")
    assert got["env"]["ATEN_CPU_CAPABILITY"] == "default" and got["torch"] == "DEFAULT"
    assert got["env"]["NPY_DISABLE_CPU_FEATURES"] == fgcore.PINNED_SIMD["NPY_DISABLE_CPU_FEATURES"]
    off = _probe(FUNCGRASP_NATIVE_SIMD="1")
    assert all(v is None for v in off["env"].values())
