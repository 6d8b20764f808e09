"""HMM templates: the batched scorer equals hmmlearn and its plain reference, Baum-Welch
recovers a known model."""

from __future__ import annotations

import json

import numpy as np
import pytest
from hmmlearn.hmm import GaussianHMM

from handlfd.errors import HandlfdError
from handlfd.segmentation.api import load_templates
from handlfd.segmentation.hmm import (
    GaussianHMM1D,
    fit_hmm,
    forward_loglik,
    forward_loglik_reference,
)
from handlfd.segmentation.templates import Templates, resample, resample_segments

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


def _segments_like_the_segmenters(rng: np.random.Generator, n: int, length: int) -> np.ndarray:
    """Segments in [0, 1] as the segmenter scores them, some far from every state (a
    feature stuck at 0 or 1)."""
    X = rng.uniform(0, 1, (n, length, 8))
    X[: n // 4] = np.clip(rng.normal(0.5, 2.0, (n // 4, length, 8)), 0.0, 1.0)
    return X


def test_vectorised_forward_equals_the_reference_and_hmmlearn() -> None:
    """The fast pass (states first, zero transitions skipped, in chunks) agrees with the
    plain one (``forward_loglik_reference``), also for a fully connected HMM and across
    chunk edges, and both with hmmlearn."""
    tpl = load_templates(None)
    rng = np.random.default_rng(3)
    X = _segments_like_the_segmenters(rng, 60, tpl.length)
    full = rng.uniform(0.1, 1.0, (5, 5))
    dense = GaussianHMM1D(
        startprob=np.full(5, 0.2),
        transmat=full / full.sum(axis=1, keepdims=True),
        means=rng.uniform(0, 1, 5),
        vars=rng.uniform(2e-3, 0.05, 5),
    )
    for hmms in [tpl.skills_[s].hmms for s in tpl.skill_names] + [[dense] * 8]:
        fast = forward_loglik(hmms, X)
        np.testing.assert_allclose(fast, forward_loglik_reference(hmms, X), rtol=1e-13, atol=0)
        for f in (0, 5):
            ref = np.array([_hmmlearn(hmms[f]).score(X[b, :, f : f + 1]) for b in range(20)])
            np.testing.assert_allclose(fast[:20, f], ref, atol=SCORE_ATOL, rtol=0)
    chunked = _all_skills_in_small_chunks(tpl, X)
    one = np.stack([forward_loglik(tpl.skills_[s].hmms, X) for s in tpl.skill_names])
    np.testing.assert_allclose(chunked, one, rtol=1e-13, atol=0)


def _all_skills_in_small_chunks(tpl: Templates, X: np.ndarray) -> np.ndarray:
    """All skills at once, in chunks of a few sequences: (S, B, F)."""
    from handlfd.segmentation.hmm import forward_loglik_many

    hmm_sets = [tpl.skills_[s].hmms for s in tpl.skill_names]
    x = np.ascontiguousarray(X.transpose(1, 2, 0))
    return forward_loglik_many(hmm_sets, x, chunk=7 * 8 * 5 * 7).transpose(0, 2, 1)


def test_scoring_all_skills_at_once_equals_scoring_each() -> None:
    tpl = load_templates(None)
    X = _segments_like_the_segmenters(np.random.default_rng(4), 33, tpl.length)
    skills = ["place", "pick_up", "locate"]
    for columns in (None, [0, 3, 5], [7, 1]):
        part = X if columns is None else X[:, :, columns]
        got = tpl.score_skills(skills, part, columns=columns, relative=True)
        for s, skill in enumerate(skills):
            want = tpl.score(skill, X, relative=True)
            want = want if columns is None else want[:, columns]
            np.testing.assert_allclose(got[s], want, rtol=1e-13, atol=0)


def test_scoring_the_first_steps_of_padded_segments_equals_scoring_them_cut_short() -> None:
    """``steps``: segment b is its first steps[b] rows (the rest padding), scored per row of
    those: as the segment cut there, on its own (the forward pass has no end state)."""
    from handlfd.segmentation.hmm import forward_loglik_many

    tpl = load_templates(None)
    rng = np.random.default_rng(7)
    X = _segments_like_the_segmenters(rng, 30, tpl.length)
    steps = np.concatenate([[1, tpl.length, 2], rng.integers(1, tpl.length + 1, 27)])
    skills = ["pick_up", "move_to"]
    got = tpl.score_skills(skills, X, steps=steps, relative=True)
    hmm_sets = [tpl.skills_[s].hmms for s in skills]
    x = np.ascontiguousarray(X.transpose(1, 2, 0))
    chunked = forward_loglik_many(hmm_sets, x, chunk=2 * 8 * 5 * 4, steps=steps)  # blocks of 4
    for b, n in enumerate(steps.tolist()):
        for s, skill in enumerate(skills):
            alone = forward_loglik(hmm_sets[s], X[b : b + 1, :n])[0]
            np.testing.assert_allclose(chunked[s, :, b], alone, rtol=1e-12, atol=0)
            relative = alone / n - tpl.skills_[skill].typical_loglik
            np.testing.assert_allclose(got[s, b], relative, rtol=1e-12, atol=1e-12)
    for bad in (np.zeros(30, dtype=np.int64), np.full(30, tpl.length + 1), steps[:5], steps / 1):
        with pytest.raises(ValueError, match="steps must be"):
            tpl.score_skills(skills, X, steps=bad)


def test_resampling_many_segments_at_once_equals_one_by_one() -> None:
    rng = np.random.default_rng(5)
    X = rng.normal(0, 1, (400, 3, 2))
    first = rng.integers(0, 300, 200)
    last = first + rng.integers(0, 99, 200)  # lengths 1 to 99 samples, some repeated
    got = resample_segments(X, first, last, 24)
    assert got.shape == (200, 24, 3, 2)
    for p, (i, j) in enumerate(zip(first, last, strict=True)):
        for k in range(3):
            np.testing.assert_allclose(got[p, :, k], resample(X[i : j + 1, k], 24), rtol=1e-14)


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
    assert data["schema"] == "handlfd.templates/2" and len(data["skills"]) == 7
    assert all(len(s["hmms"]) == 8 for s in data["skills"].values())  # 7 x 8 = 56 HMMs
    # The rule for segments no skill explains is stored with them and read back.
    assert tpl.unknown is not None and back.unknown == tpl.unknown
    assert set(data["unknown"]["turning_above"]) == set(tpl.skill_names)


def test_templates_of_version_1_read_without_the_unknown_rule(tmp_path, caplog) -> None:
    data = load_templates(None).to_json()
    data["schema"] = "handlfd.templates/1"
    del data["unknown"]
    path = tmp_path / "old.json"
    path.write_text(json.dumps(data))
    with caplog.at_level("WARNING", logger="handlfd"):
        first, second = Templates.load(path), Templates.load(path)
    assert first.unknown is None and second.unknown is None
    said = [
        r.getMessage() for r in caplog.records if "no segment is marked unknown" in r.getMessage()
    ]
    assert len(said) == 1  # said once


def test_bad_template_files(tmp_path) -> None:
    with pytest.raises(HandlfdError, match="does not exist"):
        Templates.load(tmp_path / "none.json")
    (tmp_path / "bad.json").write_text('{"schema": "something else"}')
    with pytest.raises(HandlfdError, match="not a handlfd template file"):
        Templates.load(tmp_path / "bad.json")
    (tmp_path / "broken.json").write_text('{"schema": "handlfd.templates/1", "length": 3}')
    with pytest.raises(HandlfdError, match="malformed"):
        Templates.load(tmp_path / "broken.json")
