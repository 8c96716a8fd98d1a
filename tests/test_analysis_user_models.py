"""shadelab.analysis on a user's own BRDF object (eval / sample / pdf) and on spec'd models: the chi-square
tests of sampling, the report and ``shadelab brdf check``."""

from __future__ import annotations

import numpy as np
import pytest

from shadelab.analysis import check_brdf, sampling_goodness_of_fit, write_report
from shadelab.brdf import from_spec
from shadelab.cli import main


class CosineLambert:
    """A user's Lambertian BRDF (albedo 0.8) with cosine-weighted sampling; ``pdf_scale`` != 1 makes its
    pdf disagree with what sample draws, ``weight_scale`` != 1 its weights with eval cos / pdf."""

    name = "my-lambert"

    def __init__(self, pdf_scale: float = 1.0, weight_scale: float = 1.0, uniform_sampling: bool = False):
        self.pdf_scale, self.weight_scale, self.uniform_sampling = pdf_scale, weight_scale, uniform_sampling

    def eval(self, wi, wo):
        up = (np.asarray(wi)[..., 2:3] > 0) & (np.asarray(wo)[..., 2:3] > 0)
        return np.where(up, 0.8 / np.pi, 0.0) * np.ones(3)

    def sample(self, wo, u):
        u = np.asarray(u)
        phi = 2 * np.pi * u[..., 1]
        z = u[..., 0] if self.uniform_sampling else np.sqrt(1 - u[..., 0])
        r = np.sqrt(1 - z * z)
        wi = np.stack([r * np.cos(phi), r * np.sin(phi), z], axis=-1)
        pdf = self.pdf(wo, wi)
        return wi, self.weight_scale * self.eval(wi, wo) * z[..., None] / pdf[..., None], pdf

    def pdf(self, wo, wi):
        return self.pdf_scale * np.maximum(np.asarray(wi)[..., 2], 0.0) / np.pi


def test_a_correct_user_sampler_passes_both_chi_square_tests():
    fit = sampling_goodness_of_fit(CosineLambert(), n_samples=50_000)
    assert fit.passes and fit.sample_pdf_p > 0.01 and fit.pdf_eval_p > 0.01
    assert fit.pdf_integral == pytest.approx(1.0, abs=1e-6) and fit.max_weight_error < 1e-12


def test_a_sampler_that_does_not_draw_from_its_pdf_fails_sample_against_pdf():
    # draws uniformly on the hemisphere while pdf and weights say cosine-weighted
    fit = sampling_goodness_of_fit(CosineLambert(uniform_sampling=True), n_samples=50_000)
    assert fit.sample_pdf_p < 1e-6 and not fit.passes


def test_weights_that_disagree_with_eval_cos_over_pdf_fail_pdf_against_eval():
    fit = sampling_goodness_of_fit(CosineLambert(weight_scale=1.1), n_samples=50_000)
    assert fit.sample_pdf_p > 0.01  # the directions are right
    assert fit.pdf_eval_p < 1e-6 and fit.max_weight_error == pytest.approx(0.1, rel=1e-9)


@pytest.mark.parametrize(
    "spec",
    [
        {"brdf": "microfacet", "distribution": "ggx", "alpha": 0.3},
        {"brdf": "phong", "kd": 0.3, "ks": 0.6, "exponent": 20},
        {"brdf": "plastic", "albedo": 0.5, "alpha": 0.2},
    ],
)
def test_spec_models_pass_both_chi_square_tests(spec):
    assert check_brdf(from_spec(spec), n_samples=50_000).sampling_passes


def test_the_report_accepts_user_objects_beside_specs(tmp_path):
    report = write_report(
        [CosineLambert(), "lambert"],
        tmp_path,
        n_samples=2000,
        n_pairs=500,
        sphere_resolution=24,
        family=False,
    )
    assert [m.label for m in report.models] == ["my-lambert", "lambert"]
    text = report.markdown.read_text()
    assert "`my-lambert`" in text and "user model (CosineLambert)" in text
    mine = report.models[0]
    assert mine.reciprocity.reciprocal and mine.energy.conserves
    assert mine.albedo.sampled[0] == pytest.approx([0.8, 0.8, 0.8], abs=1e-9)


def test_brdf_check_prints_the_verdicts(capsys):
    assert main(["brdf", "check", "phong:kd=0.8,ks=0.2,exponent=20", "--samples", "20000"]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert lines[0].startswith("reciprocity: NOT reciprocal")
    assert lines[1].startswith("energy: does NOT conserve energy")
    assert lines[2].startswith("chi-square, sample against pdf: passes")
    assert lines[3].startswith("chi-square, pdf against eval x cos: passes")
    assert main(["brdf", "check", "mirror"]) == 0
    assert "delta lobe" in capsys.readouterr().out
