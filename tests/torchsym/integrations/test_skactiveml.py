"""The scikit-activeml adapter against the real library, scikit-learn's checks and the core.

What scikit-activeml's own test suite checks of a query strategy (its wheel ships no test
templates, so the behaviours are mirrored here): candidates as indices or as samples give the
same choice; utilities are NaN on labelled samples and non-candidates; ``batch_size`` and
``return_utilities`` shapes; ``random_state`` reproducibility; ``missing_label``; errors for
bad input. The utilities equal torchsym's criteria on the same posterior, and one
candidate-reference pair is checked against the mutual information from scipy's bivariate
normal CDF.
"""

from __future__ import annotations

import math
import warnings

import numpy as np
import pytest
import torch
from torch.testing import assert_close

pytest.importorskip(
    "skactiveml", reason="scikit-activeml is not installed (pip install torchsym[skactiveml])"
)
pytest.importorskip("sklearn", reason="scikit-learn is not installed (scikit-activeml needs it)")

from scipy.stats import multivariate_normal
from skactiveml.classifier import ParzenWindowClassifier, SklearnClassifier
from skactiveml.pool import UncertaintySampling
from skactiveml.utils import MISSING_LABEL
from sklearn.base import clone
from sklearn.gaussian_process import GaussianProcessClassifier
from sklearn.linear_model import LogisticRegression
from sklearn.utils.estimator_checks import parametrize_with_checks

from torchsym import acquisition
from torchsym.acquisition.pending import pending_global_entropy_reduction, pending_local_entropy
from torchsym.errors import InputDataError
from torchsym.integrations.skactiveml import (
    GlobalEntropyReduction,
    GPSymbolSkClassifier,
    KernelPrior,
    LocalEntropy,
    classifier_posterior,
)
from torchsym.models import GPSymbolClassifier, as_latent_posterior
from torchsym.models.link import LOGISTIC_PROBIT_SCALE
from torchsym.testing import LatentPosteriorTestCase

F64 = torch.float64
N = 40  # pool size
ITERATIONS = 60  # GP optimiser steps (enough to converge on a handful of labels)

# SklearnClassifier warns when its GaussianProcessClassifier cannot be fitted (one labelled
# class) and falls back to label counts; the tests that fit it so expect that warning.
SKLEARN_FALLBACK = "ignore:The 'base_estimator' could not be fitted:UserWarning"


def pool(n: int = N, seed: int = 0) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(X, y_true, y)``: ``n x 2`` features, disc labels, and ``y`` with 6 of them known."""
    rng = np.random.default_rng(seed)
    X = rng.uniform(-2.0, 2.0, size=(n, 2))
    y_true = (np.linalg.norm(X, axis=1) < 1.2).astype(int)
    y = np.full(n, MISSING_LABEL)
    known = np.concatenate([np.flatnonzero(y_true == 1)[:3], np.flatnonzero(y_true == 0)[:3]])
    y[known] = y_true[known]
    return X, y_true, y


def our_classifier(**kwargs) -> GPSymbolSkClassifier:
    return GPSymbolSkClassifier(classes=[0, 1], iterations=ITERATIONS, **kwargs)


def sklearn_classifier(**kwargs) -> SklearnClassifier:
    return SklearnClassifier(GaussianProcessClassifier(random_state=0), classes=[0, 1], **kwargs)


def core_global(model, X_cand: np.ndarray, X_ref: np.ndarray, method="closed_form"):
    with torch.no_grad():
        crit = acquisition.GlobalEntropyReduction(model, torch.as_tensor(X_ref, dtype=F64), method)
        return crit(torch.as_tensor(X_cand, dtype=F64))


def core_local(model, X_cand: np.ndarray):
    with torch.no_grad():
        return acquisition.LocalEntropy(model)(torch.as_tensor(X_cand, dtype=F64))


# --------------------------------------------------------------------------- scikit-learn's checks
# Checks that scikit-activeml's own classifiers fail as well (ParzenWindowClassifier,
# SklearnClassifier; test_skipped_checks_fail_for_skactivemls_own_classifier shows it): they
# follow from SkactivemlClassifier's label handling (a missing label, NaN by default, is a legal
# value of y; y is encoded before scikit-learn's target checks could see it).
SKACTIVEML_BASE_FAILURES = {
    "check_dtype_object": "SkactivemlClassifier encodes y before type_of_target sees it",
    "check_classifiers_classes": "the default missing_label NaN does not fit string labels",
    "check_classifiers_regression_target": "SkactivemlClassifier's label encoder takes floats",
    "check_supervised_y_2d": "SkactivemlClassifier's column_or_1d does not warn",
    "check_requires_y_none": "SkactivemlClassifier's _validate_data takes len(y) of y=None",
}
# Checks that need a weighted likelihood, which GPSymbolClassifier does not have (sample
# weights other than 0 and 1 are refused with an error).
WEIGHT_FAILURES = {
    "check_sample_weights_list": "weights of 3: no weighted likelihood",
    "check_sample_weights_not_overwritten": "a weight of 10: no weighted likelihood",
    "check_sample_weight_equivalence_on_dense_data": "integer weights: no weighted likelihood",
}


@parametrize_with_checks(
    [GPSymbolSkClassifier(iterations=30)],
    expected_failed_checks=lambda est: {**SKACTIVEML_BASE_FAILURES, **WEIGHT_FAILURES},
    xfail_strict=True,
)
# check_classifiers_regression_target passes a continuous target, which skactiveml's base
# class lets through to sklearn's check_classification_targets with this warning
@pytest.mark.filterwarnings("ignore:The number of unique classes is greater:UserWarning")
def test_scikit_learn_estimator_checks(estimator, check):
    check(estimator)


@pytest.mark.parametrize("check_name", sorted(SKACTIVEML_BASE_FAILURES))
@pytest.mark.filterwarnings("ignore:The number of unique classes is greater:UserWarning")
def test_skipped_checks_fail_for_skactivemls_own_classifier(check_name):
    from sklearn.utils import estimator_checks

    check = getattr(estimator_checks, check_name)
    with pytest.raises((AssertionError, TypeError, ValueError)):
        check("ParzenWindowClassifier", ParzenWindowClassifier())


def test_sample_weights_of_zero_leave_samples_out_and_others_are_refused():
    X, _, y = pool()
    w = np.ones(N)
    w[np.flatnonzero(~np.isnan(y))[0]] = 0.0
    keep = w == 1.0
    a = our_classifier().fit(X, y, sample_weight=w).predict_proba(X)
    b = our_classifier().fit(X[keep], y[keep]).predict_proba(X)
    assert_close(torch.as_tensor(a), torch.as_tensor(b))
    with pytest.raises(InputDataError, match="sample_weight"):
        our_classifier().fit(X, y, sample_weight=np.full(N, 2.0))


# --------------------------------------------------------------------------- the classifier
def test_classifier_ignores_missing_labels_and_maps_classes():
    X, _, y = pool()
    labels = np.array(["no", "yes"])
    y_str = np.where(np.isnan(y), "none", labels[np.nan_to_num(y).astype(int)])
    clf = GPSymbolSkClassifier(
        classes=["no", "yes"], missing_label="none", iterations=ITERATIONS
    ).fit(X, y_str)
    known = ~np.isnan(y)
    ref = GPSymbolClassifier(iterations=ITERATIONS).fit(
        torch.as_tensor(X[known]), torch.as_tensor(y[known])
    )
    P = clf.predict_proba(X)
    assert P.shape == (N, 2)
    assert_close(torch.as_tensor(P[:, 1]), ref.predict_proba(torch.as_tensor(X)))
    assert_close(torch.as_tensor(P.sum(1)), torch.ones(N, dtype=F64))
    assert list(clf.classes_) == ["no", "yes"]
    pred = clf.predict(X)
    assert set(pred) <= {"no", "yes"}
    assert (pred == np.where(P[:, 1] > 0.5, "yes", "no")).all()


def test_classifier_without_labels_is_the_prior():
    X, _, _ = pool()
    clf = our_classifier().fit(X, np.full(N, MISSING_LABEL))
    assert clf.model_ is None
    assert_close(torch.as_tensor(clf.predict_proba(X)), torch.full((N, 2), 0.5, dtype=F64))
    # the prior's kernel is GPSymbolClassifier's (its kernel method, on any fitted instance)
    fitted = GPSymbolClassifier(iterations=1).fit(
        torch.as_tensor(X[:2]), torch.tensor([0.0, 1.0], dtype=F64)
    )
    prior = clf.latent_posterior()
    A, B = torch.as_tensor(X[:7]), torch.as_tensor(X[7:12])
    assert_close(prior.cross_covariance(A, B), fitted.kernel(A, B))
    mean, var = prior.marginals(A)
    assert_close(mean, torch.zeros(7, dtype=F64))
    assert_close(var, torch.full((7,), 16.0 + 1e-6, dtype=F64))


def test_classifier_refuses_more_than_two_classes():
    X, _, _ = pool()
    with pytest.raises(InputDataError, match="Only binary classification is supported"):
        GPSymbolSkClassifier(iterations=5).fit(X, np.arange(N) % 3)


class TestKernelPriorConformance(LatentPosteriorTestCase):
    """The prior a strategy scores with before any label obeys the LatentPosterior contract."""

    batch_shapes = ((),)
    n_large = 500

    def make_model(self, batch_shape, dtype, device):
        X = np.zeros((1, self.d))
        return our_classifier(lengthscale=[0.7, 1.3]).fit(X, [MISSING_LABEL]).latent_posterior()


# --------------------------------------------------------------------------- utilities = core
def test_global_utilities_equal_the_core_criterion_on_our_classifier():
    X, _, y = pool()
    clf = our_classifier().fit(X, y)
    qs = GlobalEntropyReduction(n_references=None, random_state=0)
    idx, u = qs.query(X, y, clf, fit_clf=False, return_utilities=True)
    unl = np.isnan(y)
    assert u.shape == (1, N)
    assert np.isnan(u[0, ~unl]).all()
    expected = core_global(clf.model_, X[unl], X)
    assert_close(torch.as_tensor(u[0, unl]), expected)
    assert idx[0] == np.flatnonzero(unl)[int(expected.argmax())]
    # fit_clf=True fits a clone on (X, y): the same deterministic fit, the same utilities
    _, u_fit = qs.query(X, y, our_classifier(), return_utilities=True)
    assert_close(torch.as_tensor(u_fit), torch.as_tensor(u), equal_nan=True)


def test_global_utilities_with_adf_and_given_references_equal_the_core():
    X, _, y = pool()
    X_ref = np.random.default_rng(1).uniform(-2, 2, size=(15, 2))
    clf = our_classifier().fit(X, y)
    qs = GlobalEntropyReduction(reference_X=X_ref, method="adf", random_state=0)
    _, u = qs.query(X, y, clf, fit_clf=False, return_utilities=True)
    unl = np.isnan(y)
    assert_close(torch.as_tensor(u[0, unl]), core_global(clf.model_, X[unl], X_ref, "adf"))


def test_global_utility_is_the_mutual_information_of_the_two_labels():
    """One reference: ``I(y_c; y_r)`` from the 2 x 2 table of scipy's bivariate normal CDF."""
    X, _, y = pool()
    clf = our_classifier().fit(X, y)
    x_ref = np.array([[0.3, -0.2]])
    cand = X[np.isnan(y)][:5]
    _, u = GlobalEntropyReduction(reference_X=x_ref, random_state=0).query(
        X, y, clf, fit_clf=False, candidates=cand, return_utilities=True
    )
    model = clf.model_
    Xc, Xr = torch.as_tensor(cand), torch.as_tensor(x_ref)
    mc, vc = model.marginals(Xc)
    mr, vr = model.marginals(Xr)
    cov = model.cross_covariance(Xc, Xr)[:, 0]
    expected = []
    for i in range(len(cand)):
        sc, sr = math.sqrt(1 + vc[i]), math.sqrt(1 + vr[0])
        hc, hr, rho = float(mc[i]) / sc, float(mr[0]) / sr, float(cov[i]) / (sc * sr)
        p11 = multivariate_normal(mean=[0, 0], cov=[[1, rho], [rho, 1]]).cdf([hc, hr])
        pc, pr = multivariate_normal.cdf(hc), multivariate_normal.cdf(hr)
        table = np.array([[p11, pc - p11], [pr - p11, 1 - pc - pr + p11]])
        marg = np.outer([pc, 1 - pc], [pr, 1 - pr])
        expected.append(float((table * np.log(table / marg)).sum()))
    assert_close(torch.as_tensor(u[0]), torch.tensor(expected, dtype=F64), atol=1e-6, rtol=1e-4)


def test_local_utilities_equal_the_core_and_skactivemls_entropy_sampling():
    X, _, y = pool()
    clf = our_classifier().fit(X, y)
    _, u = LocalEntropy(random_state=0).query(X, y, clf, fit_clf=False, return_utilities=True)
    unl = np.isnan(y)
    assert_close(torch.as_tensor(u[0, unl]), core_local(clf.model_, X[unl]))
    _, u_us = UncertaintySampling(method="entropy", random_state=0).query(
        X, y, clf, fit_clf=False, return_utilities=True
    )
    assert_close(torch.as_tensor(u), torch.as_tensor(u_us), equal_nan=True)


def test_utilities_on_scikit_learns_gp_classifier_equal_the_core():
    X, _, y = pool()
    clf = sklearn_classifier().fit(X, y)
    unl = np.isnan(y)
    model = as_latent_posterior(clf.estimator_)
    _, u = GlobalEntropyReduction(random_state=0).query(
        X, y, clf, fit_clf=False, return_utilities=True
    )
    assert_close(torch.as_tensor(u[0, unl]), core_global(model, X[unl], X))
    _, u = LocalEntropy(random_state=0).query(X, y, clf, fit_clf=False, return_utilities=True)
    assert_close(torch.as_tensor(u[0, unl]), core_local(model, X[unl]))


@pytest.mark.filterwarnings(SKLEARN_FALLBACK)
def test_an_unfittable_scikit_learn_classifier_scores_with_its_kernels_prior():
    X, _, _ = pool()
    y = np.full(N, MISSING_LABEL)
    y[:3] = 1  # one class only: GaussianProcessClassifier cannot fit
    clf = sklearn_classifier().fit(X, y)
    assert not clf.is_fitted_
    prior = classifier_posterior(clf)
    assert isinstance(prior, KernelPrior)
    A, B = torch.as_tensor(X[:6]), torch.as_tensor(X[6:9])
    rbf = torch.exp(-0.5 * torch.cdist(A, B) ** 2)  # scikit-learn's default 1.0 * RBF(1.0)
    assert_close(prior.cross_covariance(A, B), LOGISTIC_PROBIT_SCALE**2 * rbf)
    _, u = GlobalEntropyReduction(random_state=0).query(
        X, y, clf, fit_clf=False, return_utilities=True
    )
    unl = np.isnan(y)
    assert_close(torch.as_tensor(u[0, unl]), core_global(prior, X[unl], X))


# --------------------------------------------------------------------------- conventions
def test_strategies_are_scikit_learn_estimators_with_their_parameters():
    qs = GlobalEntropyReduction(n_references=7, method="adf", batch_selection="max")
    params = clone(qs).get_params()
    assert params == qs.get_params()
    assert params["n_references"] == 7 and params["missing_label"] is MISSING_LABEL
    assert clone(LocalEntropy(random_state=3)).get_params()["random_state"] == 3


@pytest.mark.parametrize("strategy", [GlobalEntropyReduction, LocalEntropy])
def test_candidates_as_indices_and_as_samples_give_the_same_choice(strategy):
    X, _, y = pool()
    clf = our_classifier().fit(X, y)
    cand = np.flatnonzero(np.isnan(y))[::3]
    qs = strategy(random_state=0)
    i_idx, u_idx = qs.query(X, y, clf, fit_clf=False, candidates=cand, return_utilities=True)
    i_smp, u_smp = qs.query(X, y, clf, fit_clf=False, candidates=X[cand], return_utilities=True)
    assert u_idx.shape == (1, N) and u_smp.shape == (1, len(cand))
    assert i_idx[0] == cand[i_smp[0]]
    assert_close(torch.as_tensor(u_idx[0, cand]), torch.as_tensor(u_smp[0]))
    others = np.setdiff1d(np.arange(N), cand)
    assert np.isnan(u_idx[0, others]).all()  # NaN on labelled samples and non-candidates


@pytest.mark.parametrize("strategy", [GlobalEntropyReduction, LocalEntropy])
def test_max_batches_take_the_best_utilities_in_turn(strategy):
    X, _, y = pool()
    clf = our_classifier().fit(X, y)
    qs = strategy(batch_selection="max", random_state=0)
    idx, u = qs.query(X, y, clf, fit_clf=False, batch_size=3, return_utilities=True)
    assert idx.shape == (3,) and u.shape == (3, N) and len(set(idx)) == 3
    order = np.argsort(-np.nan_to_num(u[0], nan=-np.inf))
    assert list(idx) == list(order[:3])
    for i in range(1, 3):  # row i is row i - 1 without the pick i - 1
        expected = u[i - 1].copy()
        expected[idx[i - 1]] = np.nan
        assert_close(torch.as_tensor(u[i]), torch.as_tensor(expected), equal_nan=True)
    only = qs.query(X, y, clf, fit_clf=False, batch_size=3)
    assert isinstance(only, np.ndarray) and list(only) == list(idx)


@pytest.mark.parametrize("strategy", [GlobalEntropyReduction, LocalEntropy])
def test_pending_batches_pick_each_given_the_earlier_picks(strategy):
    X, _, y = pool(24)  # a small pool: the rows after the first cost ~100x more
    clf = our_classifier().fit(X, y)
    qs = strategy(batch_selection="pending", random_state=0)
    idx, u = qs.query(X, y, clf, fit_clf=False, batch_size=3, return_utilities=True)
    assert idx.shape == (3,) and u.shape == (3, len(X)) and len(set(idx)) == 3
    unl = np.flatnonzero(np.isnan(y))
    Xt, model = torch.as_tensor(X, dtype=F64), clf.model_
    for i in range(3):
        if i == 0:
            expected = (
                core_global(model, X[unl], X)
                if strategy is GlobalEntropyReduction
                else (core_local(model, X[unl]))
            )
        elif strategy is GlobalEntropyReduction:
            expected = pending_global_entropy_reduction(model, Xt[unl], Xt, Xt[idx[:i]])
        else:
            expected = pending_local_entropy(model, Xt[unl], Xt[idx[:i]])
        row = u[i, unl]
        taken = np.isin(unl, idx[:i])
        assert np.isnan(row[taken]).all() and np.isnan(np.delete(u[i], unl)).all()
        assert_close(torch.as_tensor(row[~taken]), expected[torch.as_tensor(~taken)])
        assert idx[i] == unl[np.nanargmax(row)]
    only = qs.query(X, y, clf, fit_clf=False, batch_size=3)
    assert isinstance(only, np.ndarray) and list(only) == list(idx)


@pytest.mark.parametrize("strategy", [GlobalEntropyReduction, LocalEntropy])
def test_a_batch_larger_than_the_candidates_is_reduced_with_a_warning(strategy):
    X, _, y = pool()
    clf = our_classifier().fit(X, y)
    cand = np.flatnonzero(np.isnan(y))[:2]
    with pytest.warns(UserWarning, match="batch_size"):
        idx = strategy(random_state=0).query(
            X, y, clf, fit_clf=False, candidates=cand, batch_size=3
        )
    assert sorted(idx) == sorted(cand)


def test_random_state_breaks_ties_reproducibly():
    X, _, _ = pool()
    y = np.full(N, MISSING_LABEL)  # the prior: every local utility is log 2, all tied
    clf = our_classifier()
    picks = {int(LocalEntropy(random_state=s).query(X, y, clf)[0]) for s in range(8)}
    assert len(picks) > 1
    for s in range(3):
        a = LocalEntropy(random_state=s).query(X, y, clf, batch_size=2)
        b = LocalEntropy(random_state=s).query(X, y, clf, batch_size=2)
        assert list(a) == list(b)


def test_reference_subsample_is_seeded():
    X, _, y = pool()
    clf = our_classifier().fit(X, y)

    def utilities(seed, n_references):
        qs = GlobalEntropyReduction(n_references=n_references, random_state=seed)
        return qs.query(X, y, clf, fit_clf=False, return_utilities=True)[1]

    a, b, c = utilities(0, 10), utilities(0, 10), utilities(1, 10)
    assert_close(torch.as_tensor(a), torch.as_tensor(b), equal_nan=True)
    assert not np.allclose(a, c, equal_nan=True)
    # no more samples than n_references: the whole pool, whatever the seed
    assert_close(
        torch.as_tensor(utilities(0, N)), torch.as_tensor(utilities(1, None)), equal_nan=True
    )


def test_a_missing_label_of_its_own():
    X, _, y = pool()
    y_int = np.where(np.isnan(y), -1, y).astype(int)
    clf = GPSymbolSkClassifier(classes=[0, 1], missing_label=-1, iterations=ITERATIONS)
    qs = GlobalEntropyReduction(missing_label=-1, random_state=0)
    i_int, u_int = qs.query(X, y_int, clf, return_utilities=True)
    i_nan, u_nan = GlobalEntropyReduction(random_state=0).query(
        X, y, our_classifier(), return_utilities=True
    )
    assert i_int[0] == i_nan[0]
    assert_close(torch.as_tensor(u_int), torch.as_tensor(u_nan), equal_nan=True)
    with pytest.raises(ValueError, match="missing_label"):  # strategy and classifier differ
        GlobalEntropyReduction(random_state=0).query(X, y, clf)


def test_bad_input_is_refused():
    X, _, y = pool()
    clf = our_classifier()
    qs = GlobalEntropyReduction(random_state=0)
    with pytest.raises(TypeError, match="clf"):
        qs.query(X, y, "not a classifier")
    with pytest.raises(InputDataError, match="ParzenWindowClassifier"):
        qs.query(X, y, ParzenWindowClassifier(classes=[0, 1]))
    with pytest.raises(InputDataError, match=r"SklearnClassifier\(LogisticRegression\)"):
        qs.query(X, y, SklearnClassifier(LogisticRegression(), classes=[0, 1]))
    with pytest.raises(TypeError, match="fit_clf"):
        qs.query(X, y, clf, fit_clf=1)
    with pytest.raises(TypeError, match="return_utilities"):
        qs.query(X, y, clf, return_utilities=1)
    with pytest.raises(ValueError, match="batch_size"):
        qs.query(X, y, clf, batch_size=0)
    with pytest.raises(ValueError):  # an index out of range
        qs.query(X, y, clf, candidates=[N + 1])
    with pytest.raises(ValueError):  # candidate samples with the wrong number of features
        qs.query(X, y, clf, candidates=np.zeros((3, 5)))
    with pytest.raises(ValueError):  # y of the wrong length
        qs.query(X, y[:-1], clf)
    with pytest.raises(InputDataError, match="method"):
        GlobalEntropyReduction(method="refit").query(X, y, clf)
    with pytest.raises(InputDataError, match="batch_selection"):
        LocalEntropy(batch_selection="proportional").query(X, y, clf)
    with pytest.raises(ValueError, match="n_references"):
        GlobalEntropyReduction(n_references=0).query(X, y, clf)
    with pytest.raises(ValueError, match="features"):
        GlobalEntropyReduction(reference_X=np.zeros((4, 3))).query(X, y, clf)
    three = SklearnClassifier(GaussianProcessClassifier(), classes=[0, 1, 2])
    y3 = y.copy()
    y3[np.flatnonzero(np.isnan(y))[:2]] = 2
    with warnings.catch_warnings():
        # scikit-learn's one-vs-rest GP fit of a tiny 3-class set may not converge
        warnings.simplefilter("ignore", category=UserWarning)
        three.fit(X, y3)
    with pytest.raises(InputDataError, match="classes"):
        qs.query(X, y3, three, fit_clf=False)


def test_batch_defaults_are_the_cheap_one_for_global_and_pending_for_local():
    assert GlobalEntropyReduction().batch_selection == "max"  # "pending" costs ~100x per row
    assert LocalEntropy().batch_selection == "pending"


def test_adf_with_pending_batches_is_refused_naming_both():
    X, _, y = pool(12)
    clf = our_classifier().fit(X, y)
    qs = GlobalEntropyReduction(method="adf", batch_selection="pending")
    with pytest.raises(InputDataError, match="method='adf' with batch_selection='pending'"):
        qs.query(X, y, clf, fit_clf=False, batch_size=2)
