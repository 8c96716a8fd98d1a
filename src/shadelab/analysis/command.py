"""``shadelab brdf``: inspect reflectance models from the command line.

* ``shadelab brdf report [SPEC ...] -o DIR``: pictures and a Markdown table of reciprocity and energy checks
* ``shadelab brdf eval SPEC --theta-i 30 --theta-o 45 --phi 180``: print f_r
* ``shadelab brdf albedo SPEC``: print the directional albedo E(theta_o) rows
* ``shadelab brdf check SPEC``: print the verdicts of reciprocity, white furnace and the two chi-square
  tests of the importance sampling (:mod:`shadelab.analysis.goodness`)

SPEC: a preset or model name (``gold``, ``lambert``, ``ggx``), ``name:key=value,...`` or a .toml/.json
file with one material table (see :mod:`shadelab.analysis.specs`).
"""

from __future__ import annotations

import argparse
import sys

import numpy as np

from ..errors import ShadelabError

SPEC_HELP = (
    "a preset or model name (gold, lambert, phong, ggx, ...), NAME:key=value,... "
    "(e.g. microfacet:distribution=beckmann,alpha=0.2; lists as kd=0.5/0.4/0.3 or JSON), "
    "or a .toml/.json file with one material table"
)


def add_parser(subparsers) -> argparse.ArgumentParser:
    """Register ``brdf`` and its sub-commands on ``subparsers``; each sets ``func(args) -> int``."""
    parser = subparsers.add_parser(
        "brdf",
        help="analyse BRDFs: reciprocity, energy, lobes",
        description="Inspect reflectance models: reciprocity, energy conservation, lobes, lit spheres.",
    )
    sub = parser.add_subparsers(dest="brdf_command", required=True)

    report = sub.add_parser("report", help="write pictures and report.md with reciprocity and energy checks")
    report.add_argument(
        "specs", nargs="*", metavar="SPEC", help=SPEC_HELP + " (default: the lecture's models)"
    )
    report.add_argument("-o", "--output", required=True, metavar="DIR", help="folder for report.md and PNGs")
    report.add_argument(
        "--samples", type=_positive_int, default=40000, help="samples per angle (default 40000)"
    )
    report.add_argument(
        "--pairs", type=_positive_int, default=20000, help="reciprocity pairs (default 20000)"
    )
    report.add_argument(
        "--sphere-size", type=_positive_int, default=160, help="lit sphere pixels (default 160)"
    )
    report.add_argument("--no-family", action="store_true", help="skip the GGX albedo family plot")
    report.add_argument("--seed", type=int, default=0)
    report.set_defaults(func=run_report)

    ev = sub.add_parser("eval", help="print f_r(wi, wo) for one pair of directions")
    ev.add_argument("spec", metavar="SPEC", help=SPEC_HELP)
    ev.add_argument("--theta-i", type=float, default=30.0, help="incident polar angle, degrees (default 30)")
    ev.add_argument("--theta-o", type=float, default=30.0, help="outgoing polar angle, degrees (default 30)")
    ev.add_argument(
        "--phi",
        type=float,
        default=180.0,
        help="azimuth of wo relative to wi, degrees (default 180: mirror side)",
    )
    ev.set_defaults(func=run_eval)

    al = sub.add_parser("albedo", help="print the directional albedo E(theta_o)")
    al.add_argument("spec", metavar="SPEC", help=SPEC_HELP)
    al.add_argument("--angles", type=_positive_int, default=10, help="number of angles in 0..88 (default 10)")
    al.add_argument("--samples", type=_positive_int, default=40000, help="samples per angle (default 40000)")
    al.add_argument("--seed", type=int, default=0)
    al.set_defaults(func=run_albedo)

    ch = sub.add_parser(
        "check", help="print the verdicts: reciprocity, white furnace, chi-square tests of sampling"
    )
    ch.add_argument("spec", metavar="SPEC", help=SPEC_HELP)
    ch.add_argument("--samples", type=_positive_int, default=200000, help="samples per test (default 200000)")
    ch.add_argument("--seed", type=int, default=0)
    ch.set_defaults(func=run_check)
    return parser


def _positive_int(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a positive integer, got {text!r}") from None
    if value <= 0:
        raise argparse.ArgumentTypeError(f"expected a positive integer, got {text!r}")
    return value


def run_report(args) -> int:
    from .report import energy_word, reciprocity_word, write_report

    report = write_report(
        args.specs,
        args.output,
        n_samples=args.samples,
        n_pairs=args.pairs,
        sphere_resolution=args.sphere_size,
        family=not args.no_family,
        seed=args.seed,
    )
    for m in report.models:
        print(
            f"{m.label}: {m.kind}: reciprocity error {m.reciprocity.max_relative_error:.2e} "
            f"({reciprocity_word(m)}), max E {m.energy.furnace_max:.4f} ({energy_word(m)})"
        )
    print(f"wrote {report.markdown} and {len(report.images)} PNGs")
    return 0


def _check_angle(name: str, value: float, low: float, high: float) -> None:
    if not (low <= value <= high):
        raise ShadelabError(f"{name} = {value:g}: expected degrees in [{low:g}, {high:g}]")


def run_eval(args) -> int:
    from .directions import from_angles
    from .specs import load_brdf

    _check_angle("--theta-i", args.theta_i, 0.0, 90.0)
    _check_angle("--theta-o", args.theta_o, 0.0, 90.0)
    _, brdf = load_brdf(args.spec)
    wi = from_angles(args.theta_i, 0.0)
    wo = from_angles(args.theta_o, args.phi)
    f = brdf.eval(wi, wo)
    print(f"# {brdf.name}: wi = {_fmt(wi)}, wo = {_fmt(wo)} (local frame, normal +z)")
    print(f"f_r = {_fmt(f)} 1/sr")
    print(f"f_r cos(theta_i) = {_fmt(f * wi[2])} 1/sr")
    if brdf.is_delta:
        print("# delta lobe: f_r is 0 off the mirror direction; see `shadelab brdf albedo`")
    return 0


def run_albedo(args) -> int:
    from .energy import directional_albedo, energy_verdict
    from .specs import load_brdf

    _, brdf = load_brdf(args.spec)
    est = directional_albedo(
        brdf, np.linspace(0.0, 88.0, args.angles), n_samples=args.samples, seed=args.seed
    )
    verdict = energy_verdict(est)
    out = sys.stdout
    out.write(f"# {brdf.name}: directional albedo E(theta_o) = integral of f_r cos(theta_i) dw_i, RGB\n")
    out.write("# theta_o  E_sampled(R G B)  stderr(R G B)  E_uniform(R G B)  stderr(R G B)\n")
    for k, theta in enumerate(est.theta_o):
        uniform = (
            "-  -  -  -  -  -"
            if est.uniform is None
            else f"{_fmt(est.uniform[k])}  {_fmt(est.uniform_err[k])}"
        )
        out.write(f"{theta:6.2f}  {_fmt(est.sampled[k])}  {_fmt(est.sampled_err[k])}  {uniform}\n")
    word = "conserves energy" if verdict.conserves else "does not conserve energy"
    out.write(
        f"# white furnace: max E = {verdict.furnace_max:.5f} +- {verdict.furnace_err:.5f} "
        f"at theta_o = {verdict.theta_at_max:.1f}: {word}\n"
    )
    return 0


def run_check(args) -> int:
    """``shadelab brdf check``: one line per verdict; exit code 0 whatever the verdicts."""
    from . import check_brdf
    from .specs import load_brdf

    _, brdf = load_brdf(args.spec)
    result = check_brdf(brdf, n_samples=args.samples, seed=args.seed)
    for line in result.lines():
        print(line)
    return 0


def _fmt(v) -> str:
    return " ".join(f"{x:.6g}" for x in np.ravel(v))
