"""The joint gain of question sets against brute-force orthant sums, and the greedy choice.

The brute force (:func:`tests.torchsym.acquisition.test_pending.orthant_table`) integrates
every sign pattern of ``u = f + eps`` by nested Gauss-Legendre quadrature and never uses the
bivariate normal CDF, the pending quadrature or the ADF branches.
"""

import itertools

import numpy as np
import pytest
import torch
from torch.testing import assert_close

from tests.torchsym.acquisition.test_pending import orthant_table
from tests.torchsym.classifiers import fitted_classifier
from torchsym.acquisition import GlobalEntropyReduction
from torchsym.acquisition.joint import (
    chain_gains,
    greedy_question_set,
    individual_question_set,
    joint_gain,
    question_moments,
    question_set,
)
from torchsym.acquisition.pending import pending_global_entropy_reduction
from torchsym.errors import InputDataError
from torchsym.testing import index_inputs, random_indexed_gaussian

F64 = torch.float64


def brute_joint(mu, C, S, refs, n=64):
    """``mean_r I(y_S; y_r)`` from the ``2^(|S| + 1)`` orthant probabilities per reference."""
    out = 0.0
    for r in refs:
        P = orthant_table(mu, C, [*S, r], n)
        pr = {b: sum(p for k, p in P.items() if k[-1] == b) for b in (0, 1)}
        for s in itertools.product([0, 1], repeat=len(S)):
            ps = P[(*s, 0)] + P[(*s, 1)]
            out += sum(P[(*s, b)] * np.log(P[(*s, b)] / (ps * pr[b])) for b in (0, 1))
    return out / len(refs)


@pytest.fixture(scope="module")
def mock():
    return random_indexed_gaussian(14, seed=3)


def test_joint_gain_of_two_questions_equals_brute_force(mock):
    mu, C = mock.mean.numpy(), mock.cov.numpy()
    refs = [8, 9, 10, 11]
    X_ref = index_inputs(8, 12)
    for a, b in [(0, 1), (2, 5), (3, 4), (6, 7)]:
        got = joint_gain(mock, torch.tensor([[a], [b]], dtype=F64), X_ref)
        want = brute_joint(mu, C, [a, b], refs)
        assert_close(got, torch.tensor(want, dtype=F64), rtol=1e-7, atol=1e-10)
        # order does not matter for the exact value
        back = joint_gain(mock, torch.tensor([[b], [a]], dtype=F64), X_ref)
        assert_close(back, got, rtol=1e-7, atol=1e-10)


def test_one_question_is_the_global_criterion(mock):
    X_ref = index_inputs(8, 14)
    for a in range(4):
        got = joint_gain(mock, torch.tensor([[a]], dtype=F64), X_ref)
        want = GlobalEntropyReduction(mock, X_ref)(torch.tensor([[a]], dtype=F64))[0]
        assert_close(got, want, rtol=1e-10, atol=1e-13)


def test_chain_terms_are_the_pending_criterion(mock):
    X_ref = index_inputs(8, 14)
    qm = question_moments(mock, index_inputs(0, 3), X_ref)
    terms = chain_gains(qm, torch.tensor([0, 1, 2]))
    want1 = pending_global_entropy_reduction(mock, index_inputs(1, 2), X_ref, index_inputs(0, 1))
    assert_close(terms[1], want1[0], rtol=1e-10, atol=1e-13)
    # the m = 2 term by ADF branches, against the brute force (measured: a few 1e-3)
    mu, C = mock.mean.numpy(), mock.cov.numpy()
    brute3 = brute_joint(mu, C, [0, 1, 2], list(range(8, 14)), n=40)
    brute2 = brute_joint(mu, C, [0, 1], list(range(8, 14)), n=40)
    assert abs(float(terms[2]) - (brute3 - brute2)) < 0.03 * (brute3 - brute2) + 1e-6


def test_three_questions_by_branches_close_to_brute_force():
    m = random_indexed_gaussian(12, seed=7)
    mu, C = m.mean.numpy(), m.cov.numpy()
    got = float(joint_gain(m, index_inputs(0, 3), index_inputs(6, 10)))
    want = brute_joint(mu, C, [0, 1, 2], [6, 7, 8, 9], n=40)
    assert abs(got - want) < 0.01 * want


def test_joint_gain_is_below_the_sum_of_individual_gains(mock):
    X_ref = index_inputs(8, 14)
    X = index_inputs(0, 5)
    single = GlobalEntropyReduction(mock, X_ref)(X)
    both = joint_gain(mock, X, X_ref)
    assert float(both) <= float(single.sum()) + 1e-12
    assert float(both) >= float(single.max()) - 1e-12


def test_greedy_first_is_the_individually_best_and_the_second_exact(mock):
    X_ref = index_inputs(8, 14)
    qm = question_moments(mock, index_inputs(0, 8), X_ref)
    s = greedy_question_set(qm, 2)
    single = GlobalEntropyReduction(mock, X_ref)(index_inputs(0, 8))
    assert int(s.index[0]) == int(single.argmax())
    # the second is the argmax of the pending criterion given the first
    cond = pending_global_entropy_reduction(
        mock, index_inputs(0, 8), X_ref, index_inputs(0, 8)[s.index[:1]]
    )
    cond[s.index[0]] = -1.0
    assert int(s.index[1]) == int(cond.argmax())
    assert_close(s.gains[1], cond.max(), rtol=1e-10, atol=1e-13)
    assert_close(s.total, s.gains.sum())
    mu, C = mock.mean.numpy(), mock.cov.numpy()
    want = brute_joint(mu, C, s.index.tolist(), list(range(8, 14)))
    assert_close(s.total, torch.tensor(want, dtype=F64), rtol=1e-7, atol=1e-10)


def test_greedy_pair_is_the_best_pair_by_brute_force():
    m = random_indexed_gaussian(10, seed=11)
    mu, C = m.mean.numpy(), m.cov.numpy()
    X_ref = index_inputs(5, 10)
    s = greedy_question_set(question_moments(m, index_inputs(0, 5), X_ref), 2)
    values = {
        p: brute_joint(mu, C, list(p), list(range(5, 10)), n=48)
        for p in itertools.combinations(range(5), 2)
    }
    best = max(values.values())
    # greedy need not find the best pair, but it must not be worse than the individually best pair
    ind = individual_question_set(question_moments(m, index_inputs(0, 5), X_ref), 2)
    ind_value = values[tuple(sorted(ind.index.tolist()))]
    assert float(s.total) >= ind_value - 1e-9
    assert float(s.total) <= best + 1e-9


def test_redundant_copies_are_not_asked_twice():
    """A copy of the best question: the baseline asks both, the joint gain knows the overlap."""
    m = random_indexed_gaussian(12, seed=3)
    X_ref = index_inputs(6, 12)
    single = GlobalEntropyReduction(m, X_ref)(index_inputs(0, 6))
    best = int(single.argmax())
    X = torch.cat([index_inputs(0, 6), index_inputs(best, best + 1)])  # a copy of the best
    qm = question_moments(m, X, X_ref)
    joint = greedy_question_set(qm, 2)
    ind = individual_question_set(qm, 2)
    assert sorted(ind.index.tolist()) == sorted([best, 6])
    # asked again, the same situation tells less (only the answer's own noise is new)
    again = chain_gains(qm, torch.tensor([best, 6]))
    assert float(again[1]) < 0.5 * float(single[best])
    assert float(joint.total) >= float(joint_gain(m, X[ind.index], X_ref)) - 1e-12


def test_mask_pads_scenes_with_fewer_questions(mock):
    X_ref = index_inputs(8, 14)
    X = torch.stack([index_inputs(0, 4), index_inputs(2, 6)])  # 2 scenes x 4 x 1
    mask = torch.tensor([[True, True, False, False], [True, True, True, True]])
    qm = question_moments(mock, X, X_ref, mask)
    for q in (3, 4):
        s = greedy_question_set(qm, q)
        assert s.valid[0].tolist() == [True, True] + [False] * (q - 2)
        assert set(s.index[0, :2].tolist()) == {0, 1}
        assert_close(s.total[0], joint_gain(mock, index_inputs(0, 2), X_ref), rtol=1e-9, atol=1e-12)
        alone = greedy_question_set(question_moments(mock, index_inputs(2, 6), X_ref), q)
        assert_close(s.total[1], alone.total, rtol=1e-9, atol=1e-12)
    ind = individual_question_set(qm, 3)
    assert ind.valid[0].tolist() == [True, True, False]


def test_every_question_in_any_order_is_the_same_set():
    m = random_indexed_gaussian(12, seed=5)
    X_ref = index_inputs(6, 12)
    qm = question_moments(m, index_inputs(0, 3), X_ref)
    every = greedy_question_set(qm, 10)  # more than the scene has: all of them
    assert every.index.shape == (3,)
    mu, C = m.mean.numpy(), m.cov.numpy()
    want = brute_joint(mu, C, [0, 1, 2], list(range(6, 12)), n=40)
    assert abs(float(every.total) - want) < 0.01 * want


def test_beam_keeps_the_value_close_to_full_enumeration():
    m = random_indexed_gaussian(20, seed=2)
    X_ref = index_inputs(10, 20)
    qm = question_moments(m, index_inputs(0, 9), X_ref)
    order = torch.arange(9)
    full = chain_gains(qm, order, max_branches=512).sum()
    beam = chain_gains(qm, order, max_branches=16).sum()
    assert abs(float(beam - full)) < 0.05 * float(full)


def test_batched_scenes_equal_one_call_each():
    clf = fitted_classifier()
    g = torch.Generator().manual_seed(0)
    X = torch.rand(3, 6, 2, generator=g, dtype=F64) * 4 - 2
    X_ref = torch.rand(20, 2, generator=g, dtype=F64) * 4 - 2
    batched = greedy_question_set(question_moments(clf, X, X_ref), 3)
    for i in range(3):
        one = greedy_question_set(question_moments(clf, X[i], X_ref), 3)
        assert one.index.tolist() == batched.index[i].tolist()
        assert_close(one.gains, batched.gains[i], rtol=1e-9, atol=1e-12)


@pytest.mark.parametrize("dtype", [torch.float32, torch.float64])
def test_dtype_and_device_follow_the_tensors(dtype):
    m = random_indexed_gaussian(12, seed=3, dtype=dtype)
    X_ref = index_inputs(6, 12, dtype=dtype)
    qm = question_moments(m, index_inputs(0, 6, dtype=dtype), X_ref)
    for choice in ("joint", "individual"):
        s = question_set(qm, 4, choice)
        assert s.gains.dtype == dtype and s.total.dtype == dtype
        assert s.index.dtype == torch.long
    s64 = question_set(
        question_moments(
            random_indexed_gaussian(12, seed=3), index_inputs(0, 6), index_inputs(6, 12)
        ),
        4,
    )
    s32 = question_set(qm, 4)
    assert s32.index.tolist() == s64.index.tolist()
    assert_close(s32.total.double(), s64.total, rtol=2e-4, atol=1e-6)


@pytest.mark.skipif(not torch.cuda.is_available(), reason="no GPU")
def test_runs_on_the_gpu():
    m = random_indexed_gaussian(12, seed=3, device="cuda")
    qm = question_moments(m, index_inputs(0, 6, device="cuda"), index_inputs(6, 12, device="cuda"))
    s = greedy_question_set(qm, 4)
    assert s.total.device.type == "cuda"
    cpu = greedy_question_set(
        question_moments(
            random_indexed_gaussian(12, seed=3), index_inputs(0, 6), index_inputs(6, 12)
        ),
        4,
    )
    assert_close(s.total.cpu(), cpu.total, rtol=1e-9, atol=1e-12)


def test_bad_input_is_refused(mock):
    qm = question_moments(mock, index_inputs(0, 4), index_inputs(8, 12))
    with pytest.raises(InputDataError):
        greedy_question_set(qm, 0)
    with pytest.raises(InputDataError):
        question_set(qm, 2, "best")  # type: ignore[arg-type]
    with pytest.raises(InputDataError):
        question_moments(
            mock, index_inputs(0, 4), index_inputs(8, 12), torch.ones(3, dtype=torch.bool)
        )
