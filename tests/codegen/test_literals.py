"""Printed literals read back as the same binary64 / binary32 value (checked by C and by Python)."""

from __future__ import annotations

import struct
import subprocess

import numpy as np
from cbuild import CFLAGS, cc
from hypothesis import given
from hypothesis import strategies as st

from higs_cli.codegen.literals import c_double, c_float


@given(st.floats(allow_nan=False, allow_infinity=False))
def test_double_round_trip(x):
    s = c_double(x)
    assert struct.pack("<d", float(s)) == struct.pack("<d", x)        # same bits, also -0.0
    assert "." in s or "e" in s                                         # a double literal, never an int


@given(st.floats(allow_nan=False, allow_infinity=False, width=32))
def test_float_round_trip(x):
    s = c_float(x)
    assert s.endswith("f")
    assert np.float32(s[:-1]).tobytes() == np.float32(x).tobytes()


def test_c_compiler_reads_the_same_bits(tmp_path):
    rng = np.random.default_rng(7)
    xs = [0.1, -0.0, 5e-324, 2.2250738585072014e-308, 1.7976931348623157e308, 1 / 3, 0.5617, 11516 / 80000]
    xs += list(rng.standard_normal(20) * 10.0 ** rng.integers(-300, 300, 20))
    fs = [0.1, -0.0, 1e-45, 3.4028234663852886e38, 0.5617, 11516 / 80000]
    src = "#include <stdio.h>\n#include <string.h>\nint main(void){\n"
    src += "static const double d[] = {" + ", ".join(c_double(x) for x in xs) + "};\n"
    src += "static const float f[] = {" + ", ".join(c_float(x) for x in fs) + "};\n"
    src += ("unsigned long long b; unsigned int c; size_t i;\n"
            "for (i = 0; i < sizeof d / sizeof d[0]; ++i) { memcpy(&b, &d[i], 8); printf(\"%llu\\n\", b); }\n"
            "for (i = 0; i < sizeof f / sizeof f[0]; ++i) { memcpy(&c, &f[i], 4); printf(\"%u\\n\", c); }\n"
            "return 0; }\n")
    (tmp_path / "lit.c").write_text(src)
    subprocess.run([cc(), *CFLAGS, str(tmp_path / "lit.c"), "-o", str(tmp_path / "lit")], check=True)
    out = [int(v) for v in subprocess.run([str(tmp_path / "lit")], check=True, capture_output=True,
                                          text=True).stdout.split()]
    want = [struct.unpack("<Q", struct.pack("<d", x))[0] for x in xs]
    want += [int(np.float32(x).view(np.uint32)) for x in fs]
    assert out == want
