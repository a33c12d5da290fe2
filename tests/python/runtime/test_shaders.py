"""The shipped run-time shader files compile with glslang (the Khronos reference front end):
the GLSL as ESSL 3.00 and as desktop GLSL 4.50 fragment shaders, the HLSL (glslang's HLSL front
end, to SPIR-V), each with a main that calls every function. (WGSL and GLSL also go through
naga in crates/prt-runtime/tests/shaders.rs; the arithmetic is checked there.)"""
import subprocess

import pytest

from rt_common import SHADERS, glslang

GLSL_MAIN = """
layout(location = 0) out vec4 o_color;
void main() {
    float t[16]; vec3 tc[16]; vec3 l[16]; vec4 t4[4];
    for (int i = 0; i < 16; i++) { t[i] = float(i); tc[i] = vec3(t[i]); l[i] = vec3(1.0); }
    for (int i = 0; i < 4; i++) { t4[i] = vec4(1.0); }
    vec3 lo[16];
    prt_rotate_light(mat3(1.0), l, lo);
    o_color = vec4(prt_transfer_dot(t, lo) + prt_transfer_dot_rgb(tc, l)
        + prt_transfer_dot_v4(t4, t4, t4, t4) + prt_transfer_dot_v4_rgb(t4, t4, t4, t4, t4, t4), 1.0);
}
"""

HLSL_MAIN = """
float4 main() : SV_Target {
    float t[16]; float3 tc[16]; float3 l[16]; float4 t4[4];
    for (int i = 0; i < 16; i++) { t[i] = i; tc[i] = float3(i, i, i); l[i] = float3(1, 1, 1); }
    for (int k = 0; k < 4; k++) { t4[k] = float4(1, 1, 1, 1); }
    float3 lo[16];
    prt_rotate_light(float3x3(1, 0, 0, 0, 1, 0, 0, 0, 1), l, lo);
    return float4(prt_transfer_dot(t, lo) + prt_transfer_dot_rgb(tc, l)
        + prt_transfer_dot_v4(t4, t4, t4, t4) + prt_transfer_dot_v4_rgb(t4, t4, t4, t4, t4, t4), 1);
}
"""


def run(args):
    r = subprocess.run([glslang(), *args], capture_output=True, text=True)
    assert r.returncode == 0, f"{' '.join(args)}: {r.stdout}{r.stderr}"


@pytest.mark.parametrize("header", ["#version 300 es\nprecision highp float;\n", "#version 450\n"])
def test_glsl_compiles(tmp_path, header):
    f = tmp_path / "t.frag"
    f.write_text(header + (SHADERS / "prt_runtime.glsl").read_text() + GLSL_MAIN)
    run([str(f)])


def test_hlsl_compiles(tmp_path):
    f = tmp_path / "t.hlsl"
    f.write_text((SHADERS / "prt_runtime.hlsl").read_text() + HLSL_MAIN)
    run(["-D", "-V", "-e", "main", "-S", "frag", "-o", str(tmp_path / "t.spv"), str(f)])


def test_hlsl_is_the_glsl_modulo_types():
    """The HLSL and GLSL texts are the same statements: equal after mapping the type names, the
    out-parameter array syntax and `mul(r, v)` back to GLSL."""
    hlsl = (SHADERS / "prt_runtime.hlsl").read_text()
    glsl = (SHADERS / "prt_runtime.glsl").read_text()
    lines = []
    for line in hlsl.splitlines(keepends=True):
        if "mul(r, " in line:  # prt_sh_basis(mul(r, v), y); -> prt_sh_basis(r * v, y);
            assert line.endswith(")), y);\n")
            line = line.replace("mul(r, ", "r * ")[:-len(")), y);\n")] + "), y);\n"
        lines.append(line)
    h = "".join(lines)
    for a, b in (("float3x3", "mat3"), ("float3", "vec3"), ("float4", "vec4")):
        h = h.replace(a, b)
    assert h == glsl
