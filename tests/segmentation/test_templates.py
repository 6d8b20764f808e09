"""HMM templates: the batched scorer equals hmmlearn, Baum-Welch recovers a known model."""

from __future__ import annotations

import json

import numpy as np
import pytest
from hmmlearn.hmm import GaussianHMM

from handlfd.errors import HandlfdError
from handlfd.segmentation.api import load_templates
from handlfd.segmentation.templates import GaussianHMM1D, Templates, fit_hmm, forward_loglik

SCORE_ATOL = 1e-8


def _hmmlearn(h: GaussianHMM1D) -> GaussianHMM:
    m = GaussianHMM(n_components=h.means.size, covariance_type="diag", init_params="", params="")
    m.startprob_, m.transmat_ = h.startprob, h.transmat
    m.means_, m.covars_ = h.means[:, None], h.vars[:, None]
    return m


def test_batched_forward_equals_hmmlearn() -> None:
    tpl = load_templates(None)
    rng = np.random.default_rng(0)
    X = rng.uniform(0, 1, (15, tpl.length, len(tpl.features)))
    for skill in tpl.skill_names:
        hmms = tpl.skills_[skill].hmms
        ll = forward_loglik(hmms, X)
        for f, h in enumerate(hmms):
            ref = np.array([_hmmlearn(h).score(X[b, :, f : f + 1]) for b in range(X.shape[0])])
            np.testing.assert_allclose(ll[:, f], ref, atol=SCORE_ATOL, rtol=0)


def test_baum_welch_recovers_a_known_left_to_right_model() -> None:
    rng = np.random.default_rng(1)
    true_means = np.array([0.1, 0.5, 0.9])
    seqs = []
    for _ in range(30):  # 3 states of 8 samples each, noise 0.03
        seqs.append(np.concatenate([m + rng.normal(0, 0.03, 8) for m in true_means]))
    h = fit_hmm(seqs, n_states=3)
    np.testing.assert_allclose(np.sort(h.means), true_means, atol=0.03)
    assert np.all(np.tril(h.transmat, -1) < 1e-9)  # still left-to-right
    assert np.all(h.vars < 0.01)


def test_templates_round_trip_through_json(tmp_path) -> None:
    tpl = load_templates(None)
    path = tpl.save(tmp_path / "t.json")
    back = Templates.load(path)
    X = np.random.default_rng(2).uniform(0, 1, (4, tpl.length, len(tpl.features)))
    for skill in tpl.skill_names:
        np.testing.assert_allclose(back.score(skill, X), tpl.score(skill, X), atol=1e-6)
    data = json.loads(path.read_text())
    assert data["schema"] == "handlfd.templates/1" and len(data["skills"]) == 7
    assert all(len(s["hmms"]) == 8 for s in data["skills"].values())  # 7 x 8 = 56 HMMs


def test_bad_template_files(tmp_path) -> None:
    with pytest.raises(HandlfdError, match="does not exist"):
        Templates.load(tmp_path / "none.json")
    (tmp_path / "bad.json").write_text('{"schema": "something else"}')
    with pytest.raises(HandlfdError, match="not a handlfd template file"):
        Templates.load(tmp_path / "bad.json")
    (tmp_path / "broken.json").write_text('{"schema": "handlfd.templates/1", "length": 3}')
    with pytest.raises(HandlfdError, match="malformed"):
        Templates.load(tmp_path / "broken.json")
