"""Every command and code block of README.md and docs/*.md, as a user of a fresh clone would run it.

Run as written, in a fresh Python process whose working folder holds the clone's ``examples/`` (and
nothing of ``../shared``): every ```python block; the cheap ``shadelab brdf eval`` / ``albedo`` / ``check``
commands. Loaded as written: every ```toml block (a whole scene through ``load_scene``, a material table
through ``from_spec``). Checked without running in full, said per case below: the renders, comparisons,
reports and warm-up (their arguments through the real parser and, where they name a scene, its loading:
the whole render costs minutes), the install and test lines (what CI itself runs), the benchmarks
(compiled, not run), the synopses (every option they name is an option of that command) and the error
examples of docs/brdf.md (each produced by the input it describes).
"""

from __future__ import annotations

import os
import re
import shlex
import subprocess
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
DOCS = [REPO / "README.md", *sorted((REPO / "docs").glob("*.md"))]
FENCE = re.compile(r"```(\w*)\n(.*?)```", re.S)
INLINE = re.compile(r"`((?:\.venv/bin/)?shadelab [^`]+)`")

# commands that render, compare, write a whole report or compile every kernel: parsed and their scene
# loaded, not run (minutes each); the brdf commands below them run as written
CHEAP = ("brdf eval", "brdf albedo", "brdf check")
# prose naming a command with a placeholder file, or a command without its arguments
PLACEHOLDERS = (
    "shadelab brdf",
    "shadelab render",
    "shadelab render model.glb -o out.png",
    "shadelab render scene.toml",
    "shadelab render --aux",
)


def _blocks(lang: str) -> list[tuple[str, str]]:
    out = []
    for path in DOCS:
        for i, (kind, body) in enumerate(FENCE.findall(path.read_text())):
            if kind == lang:
                out.append((f"{path.name}#{i + 1}", body))
    return out


def _commands() -> list[tuple[str, str]]:
    """(where, command) for every inline `shadelab ...` and every shadelab line of the sh blocks."""
    out = []
    for path in DOCS:
        text = path.read_text()
        out += [(path.name, c) for c in INLINE.findall(text)]
        for kind, body in FENCE.findall(text):
            if kind != "sh":
                continue
            for line in body.splitlines():
                for part in line.split("#")[0].split("&&"):
                    part = part.strip()
                    if part.startswith((".venv/bin/shadelab ", "shadelab ")) and "[" not in part:
                        out.append((path.name, part))
    return out


@pytest.fixture(scope="module")
def clone(tmp_path_factory) -> Path:
    """A working folder like a fresh clone's root: examples/ and nothing else."""
    root = tmp_path_factory.mktemp("clone")
    (root / "examples").symlink_to(REPO / "examples")
    return root


@pytest.mark.parametrize("where, code", _blocks("python"), ids=lambda v: v if "#" in str(v) else "")
def test_python_blocks_run_as_written(clone, where, code):
    env = dict(os.environ, MPLBACKEND="Agg")
    result = subprocess.run(
        [sys.executable, "-c", code], cwd=clone, capture_output=True, text=True, env=env, timeout=600
    )
    assert result.returncode == 0, f"{where}:\n{result.stderr[-2000:]}"


@pytest.mark.parametrize("where, text", _blocks("toml"), ids=lambda v: v if "#" in str(v) else "")
def test_toml_blocks_load(tmp_path, where, text):
    import tomllib

    from shadelab.brdf import from_spec
    from shadelab.brdf.spec import MODEL_KEYS
    from shadelab.scene import load_scene

    doc = tomllib.loads(text)
    if "scene" in doc and "axes" in doc:  # a sweep file, placed where its scene path points: examples/sweeps
        from shadelab.sweep.spec import read_sweep

        folder = tmp_path / "examples" / "sweeps"
        folder.mkdir(parents=True)
        (tmp_path / "examples" / "scenes").symlink_to(REPO / "examples" / "scenes")
        (tmp_path / "examples" / "data").symlink_to(REPO / "examples" / "data")
        (folder / "doc.toml").write_text(text)
        assert read_sweep(folder / "doc.toml")
        return
    if "objects" in doc:  # a whole scene, placed where its mesh paths point: a folder of examples/scenes
        folder = tmp_path / "scenes" / "doc"
        folder.mkdir(parents=True)
        (tmp_path / "data").symlink_to(REPO / "examples" / "data")
        (folder / "scene.toml").write_text(text)
        assert load_scene(folder / "scene.toml").meshes
        return
    for name, table in doc["materials"].items():
        spec = {k: v for k, v in table.items() if k not in ("emission", "two_sided")}
        if spec["brdf"] == "measured":  # its data file is the user's: the keys are checked
            assert set(spec) <= {"brdf", *MODEL_KEYS["measured"]}, f"{where}: {name}"
        else:
            from_spec(spec)


@pytest.mark.parametrize("where, command", _commands())
def test_commands_run_or_parse_as_written(clone, where, command, capsys):
    from shadelab.cli import build_parser

    words = shlex.split(command)[1:]  # without the program: shadelab or .venv/bin/shadelab
    parser = build_parser()
    if command in PLACEHOLDERS or any(w.isupper() for w in words):  # SPEC, DIR, SCENE: name the command
        subcommands = parser._subparsers._group_actions[0].choices
        assert words[0] in subcommands, f"{where}: {command!r}"
        return
    text = " ".join(words)
    if text.startswith(CHEAP):  # run as written
        from shadelab.cli import main

        cwd = os.getcwd()
        os.chdir(clone)
        try:
            assert main(words) == 0, capsys.readouterr().err
        finally:
            os.chdir(cwd)
        return
    args = parser.parse_args(words)  # an expensive one: parsed, its scene loaded
    scene = getattr(args, "scene", None)
    if scene is not None:
        from shadelab.scene import load_scene

        assert load_scene(clone / scene).meshes
    assert callable(args.func)


def _synopsis_options() -> list[tuple[str, list[str], str]]:
    """(command words, options) named by the synopses: README's ``` block and docs/analysis.md's sh block."""
    out = []
    for where, body in _blocks("") + _blocks("sh"):
        for line in body.splitlines():
            line = line.split("#")[0].strip()
            if not line.startswith("shadelab ") or "[" not in line and "SPEC" not in line:
                continue
            words = line.split()
            command = [w for w in words[1:3] if re.fullmatch(r"[a-z]+", w)]
            for piece in line.split("|") if words[1] == "brdf" else [line]:
                sub = re.findall(r"\b(report|eval|albedo|check)\b", piece)
                cmd = command[:1] + sub[:1] if words[1] == "brdf" else command[:1]
                out.append((where, cmd, re.findall(r"--[a-z][a-z-]*", piece)))
    return out


@pytest.mark.parametrize("where, command, options", _synopsis_options())
def test_synopses_name_real_options(where, command, options):
    from shadelab.cli import build_parser

    parser = build_parser()
    actions = parser._subparsers._group_actions[0].choices[command[0]]
    if len(command) > 1:
        actions = actions._subparsers._group_actions[0].choices[command[1]]
    known = {o for a in actions._actions for o in a.option_strings}
    assert set(options) <= known, f"{where}: shadelab {' '.join(command)} has no {set(options) - known}"


def test_install_and_benchmark_lines_name_real_files():
    # the install and test lines are what CI runs on a clean clone; the benchmarks take minutes: compiled
    import py_compile

    body = "\n".join(b for _, b in _blocks("sh"))
    for script in re.findall(r"python (benchmarks/\w+\.py)", body):
        py_compile.compile(str(REPO / script), doraise=True)
    assert "pip install -q -e '.[test]'" in body and (REPO / "pyproject.toml").is_file()


BRDF_ERRORS = {
    "brdf = 'lamber': unknown model": {"brdf": "lamber"},
    "brdf 'lambert': unknown key 'albdo'": {"brdf": "lambert", "albdo": 0.5},
    "brdf 'microfacet': alpha = -0.1: must be >= 0": {"brdf": "microfacet", "alpha": -0.1},
    "brdf 'lambert': albedo = 1.5: each value must be in [0, 1]": {"brdf": "lambert", "albedo": 1.5},
    "brdf 'plastic': eta = 0.0: must be > 0": {"brdf": "plastic", "eta": 0.0},
    "brdf 'microfacet': distribution = 'cauchy': unknown": {"brdf": "microfacet", "distribution": "cauchy"},
}


def test_the_error_examples_of_the_brdf_docs_are_what_the_code_says():
    from shadelab.brdf import from_spec
    from shadelab.errors import ShadelabError

    (block,) = [b for w, b in _blocks("") if w.startswith("brdf.md")]
    lines = block.strip().splitlines()
    assert len(lines) == len(BRDF_ERRORS)
    for line in lines:
        (prefix,) = [p for p in BRDF_ERRORS if line.startswith(p)]
        with pytest.raises(ShadelabError) as e:
            from_spec(BRDF_ERRORS[prefix])
        assert str(e.value).startswith(line.split("...")[0].rstrip(", ")), line
