"""``shadelab brdf report / eval / albedo``: files, the verdicts in the table, printed values, errors."""

from __future__ import annotations

import argparse
import math

import pytest
from PIL import Image

from shadelab.analysis import command
from shadelab.analysis.report import write_report

REPORT_SPECS = [
    "lambert",
    "phong:kd=0.8,ks=0.2,exponent=20",
    "phong:kd=0.8,ks=0.2,normalized=true",
    "ggx",
    "mirror",
]


def run_brdf(argv: list[str]) -> int:
    """Parse ``shadelab brdf ...`` with this module's parser alone and run it."""
    parser = argparse.ArgumentParser(prog="shadelab")
    command.add_parser(parser.add_subparsers(dest="command", required=True))
    args = parser.parse_args(["brdf", *argv])
    return args.func(args)


def table_rows(markdown: str) -> dict[str, list[str]]:
    """The Results table: material label -> its cells."""
    rows = {}
    for line in markdown.splitlines():
        if line.startswith("| `"):
            cells = [c.strip() for c in line.strip("|").split("|")]
            rows[cells[0].strip("`")] = cells
    return rows


@pytest.fixture(scope="module")
def report(tmp_path_factory):
    out = tmp_path_factory.mktemp("report")
    return write_report(REPORT_SPECS, out, n_samples=4000, n_pairs=3000, sphere_resolution=40)


def test_report_writes_markdown_and_pngs(report):
    names = {p.name for p in report.images}
    for slug in ("lambert", "ggx", "mirror"):
        assert {f"lobe_{slug}.png", f"lobe3d_{slug}.png", f"sphere_{slug}.png"} <= names
    assert {"albedo.png", "albedo_family.png", "fresnel.png"} <= names
    for path in report.images:
        with Image.open(path) as im:
            assert im.format == "PNG" and im.size[0] > 100
    text = report.markdown.read_text(encoding="utf-8")
    for path in report.images:
        assert f"]({path.name})" in text  # every picture is linked from report.md
    assert not list(report.markdown.parent.glob(".*"))  # no temporary files left behind


def test_report_table_has_the_lectures_verdicts(report):
    rows = table_rows(report.markdown.read_text(encoding="utf-8"))
    assert set(rows) == set(REPORT_SPECS)
    verdicts = {label: (cells[3], cells[7]) for label, cells in rows.items()}
    assert verdicts["lambert"] == ("reciprocal", "conserves energy")
    assert verdicts["phong:kd=0.8,ks=0.2,exponent=20"] == ("not reciprocal", "does not conserve energy")
    assert verdicts["phong:kd=0.8,ks=0.2,normalized=true"] == ("reciprocal", "conserves energy")
    assert verdicts["ggx"] == ("reciprocal", "conserves energy")
    assert verdicts["mirror"] == ("reciprocal", "conserves energy")
    assert float(rows["phong:kd=0.8,ks=0.2,exponent=20"][2]) > 0.5  # reciprocity error
    assert float(rows["ggx"][2]) < 1e-12


def test_report_states_the_lectures_claims(report):
    text = report.markdown.read_text(encoding="utf-8")
    for claim in (
        "Classic Phong is not reciprocal: **confirmed**",
        "Classic Phong does not conserve energy: **confirmed**",
        "Lambert is reciprocal: **confirmed**",
        "Normalized Phong is reciprocal: **confirmed**",
        "Microfacet models with Smith G are reciprocal: **confirmed**",
    ):
        assert claim in text
    assert "CONTRADICTED" not in text


def test_report_command(tmp_path, capsys):
    out = tmp_path / "r"
    rc = run_brdf(
        [
            "report",
            "lambert",
            "gold",
            "-o",
            str(out),
            "--samples",
            "2000",
            "--pairs",
            "500",
            "--sphere-size",
            "32",
            "--no-family",
        ]
    )
    assert rc == 0
    printed = capsys.readouterr().out
    assert "gold: microfacet" in printed and "wrote" in printed
    assert (out / "report.md").is_file() and (out / "sphere_gold.png").is_file()
    assert not (out / "albedo_family.png").exists()


def test_eval_command_prints_lambert_value(capsys):
    assert run_brdf(["eval", "lambert:albedo=0.5", "--theta-i", "60", "--theta-o", "10", "--phi", "90"]) == 0
    lines = capsys.readouterr().out.splitlines()
    f_line = next(line for line in lines if line.startswith("f_r = "))
    values = [float(x) for x in f_line.split()[2:5]]
    assert values == pytest.approx([0.5 / math.pi] * 3, rel=1e-5)
    cos_line = next(line for line in lines if line.startswith("f_r cos(theta_i) = "))
    assert float(cos_line.split()[3]) == pytest.approx(0.5 / math.pi * 0.5, rel=1e-5)


def test_albedo_command_prints_rows(capsys):
    assert run_brdf(["albedo", "lambert:albedo=0.25/0.5/0.75", "--angles", "4", "--samples", "1000"]) == 0
    out = capsys.readouterr().out.splitlines()
    rows = [line.split() for line in out if not line.startswith("#")]
    assert [float(r[0]) for r in rows] == pytest.approx([0.0, 88 / 3, 176 / 3, 88.0], abs=0.01)
    for r in rows:
        assert [float(x) for x in r[1:4]] == pytest.approx([0.25, 0.5, 0.75], rel=1e-9)
    assert "conserves energy" in out[-1]


@pytest.fixture
def cli_main():
    """The real ``shadelab`` entry point."""
    from shadelab.cli import main

    return main


@pytest.mark.parametrize(
    "argv, fragment",
    [
        (["brdf", "eval", "golld"], "BRDF spec 'golld': "),
        (["brdf", "albedo", "phong:kd"], "expected key=value"),
        (["brdf", "eval", "lambert", "--theta-i", "120"], "--theta-i = 120: expected degrees in [0, 90]"),
        (
            ["brdf", "report", "lambert", "nosuch.toml", "-o", "unused"],
            "nosuch.toml: BRDF spec file not found",
        ),
    ],
)
def test_bad_specs_exit_2_with_one_line(cli_main, capsys, argv, fragment, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    assert cli_main(argv) == 2
    err = capsys.readouterr().err
    assert err.startswith("shadelab: error: ") and fragment in err
    assert err.count("\n") == 1
    assert not (tmp_path / "unused").exists()  # nothing written when a SPEC is bad
