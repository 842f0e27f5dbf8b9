"""The GLSL files: package data, one preamble per target, valid GLSL 3.30 and ES 3.00.

glslangValidator (Debian's glslang-tools, installed by ``make test``) is the reference
compiler for both languages: every stage of every program, with each set of defines the
renderer uses, compiles and links under both preambles. The renderer's own compile
under llvmpipe is in every render test.
"""

from __future__ import annotations

import shutil
import subprocess
from importlib import resources

import pytest

from leafwind.errors import RenderError
from leafwind.render import shaders as S

GLSLANG = shutil.which("glslangValidator")
needs_glslang = pytest.mark.skipif(GLSLANG is None, reason="glslangValidator not installed "
                                   "(apt-get install glslang-tools; make test does)")

#: Programs as the renderer (and a WebGL2 page) link them: (vertex, fragment, defines).
LINKED = [
    ("pose.vert", "pose.frag", ("PART_LEAF",)),
    ("pose.vert", "pose.frag", ("PART_LEAF", "FLUTTER")),
    ("pose.vert", "pose.frag", ("PART_TWIG",)),
    ("pose.vert", "pose.frag", ("PART_STRUCT",)),
    # The web page's live wind (docs/web.md).
    ("pose.vert", "pose.frag", ("PART_LEAF", "FLUTTER", "LIVE")),
    ("pose.vert", "pose.frag", ("PART_TWIG", "LIVE")),
    ("pose.vert", "pose.frag", ("PART_STRUCT", "LIVE")),
    ("draw.vert", "lit.frag", ()),
    ("draw.vert", "lit.frag", ("CLASSIC",)),
    ("draw.vert", "shadow.frag", ("SHADOW",)),
    ("draw.vert", "shadow.frag", ("CAPTURE",)),
    ("sky.vert", "sky.frag", ()),
    ("sky.vert", "sky.frag", ("CLASSIC",)),
]


def _validate(tmp_path, target, stages):
    """glslangValidator -l on the stages [(program, defines)], its exit code and log."""
    paths = []
    for i, (prog, names) in enumerate(stages):
        p = tmp_path / f"{target}_{i}.{prog.rsplit('.', 1)[1]}"
        p.write_text(S.source(prog, target, *names))
        paths.append(str(p))
    r = subprocess.run([GLSLANG, "-l", *paths], capture_output=True, text=True, timeout=60)
    return r.returncode, r.stdout + r.stderr


def test_files_are_package_data():
    files = {f for prog in S.PROGRAMS.values() for f in prog}
    root = resources.files("leafwind.render").joinpath("glsl")
    on_disk = {p.name for p in root.iterdir() if p.name.endswith((".glsl", ".vert", ".frag"))}
    assert files == on_disk  # every file is used, every used file is there
    for f in files:
        text = S.glsl_file(f)
        assert "#version" not in text and "precision " not in text  # the preamble's job
        assert text.endswith("\n")


def test_preamble_per_target():
    gl = S.source("pose.vert", "glsl330", "PART_LEAF")
    es = S.source("pose.vert", "es300", "PART_LEAF")
    assert gl.startswith("#version 330 core\n#define PART_LEAF\n")
    assert es.startswith("#version 300 es\n")
    assert "precision highp float;" in es and "precision highp sampler2D;" in es
    # The bodies are the same text: only the preamble differs.
    assert gl.split("#define PART_LEAF\n", 1)[1] == es.split("#define PART_LEAF\n", 1)[1]
    # The renderer's constants are the bodies of the same files.
    assert gl == S.defines("PART_LEAF") + S.MOTION_GLSL + S.POSE_VERTEX
    assert S.source("draw.vert", "glsl330", "SHADOW") == S.defines("SHADOW") + S.VERTEX
    for f in S.PROGRAMS["motion"]:
        assert S.glsl_file(f) in S.MOTION_GLSL


def test_bad_target_and_program():
    with pytest.raises(RenderError) as e:
        S.preamble("glsl450")
    assert e.value.param == "target" and e.value.value == "glsl450"
    with pytest.raises(RenderError) as e:
        S.source("nope.vert")
    assert e.value.param == "program"


@needs_glslang
@pytest.mark.parametrize("target", S.TARGETS)
def test_programs_compile_and_link(tmp_path, target):
    for vert, frag, names in LINKED:
        rc, log = _validate(tmp_path, target, [(vert, names), (frag, names)])
        assert rc == 0, f"{target} {vert}+{frag} {names}: {log}"


@needs_glslang
def test_validator_enforces_es_rules(tmp_path):
    """The control: a line legal in GLSL 3.30 (an implicit int-to-float conversion) that
    GLSL ES 3.00 forbids fails under the ES preamble only, so the ES check has teeth."""
    ok = {}
    for target in S.TARGETS:
        p = tmp_path / f"{target}.vert"
        p.write_text(S.preamble(target) + "void main() { float x = 1; gl_Position = vec4(x); }\n")
        ok[target] = subprocess.run([GLSLANG, str(p)], capture_output=True).returncode == 0
    assert ok == {"glsl330": True, "es300": False}
