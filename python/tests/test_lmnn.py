"""csd.LMNN as a scikit-learn estimator."""
import numpy as np
import pytest
from sklearn.base import clone
from sklearn.model_selection import GridSearchCV, cross_val_score
from sklearn.neighbors import KNeighborsClassifier
from sklearn.pipeline import make_pipeline
from sklearn.utils.estimator_checks import parametrize_with_checks

import csd

# scikit-learn's checks fit on 2 to 10 features: n_components=None (n_features) there, as
# the default 44 rows of L cannot exceed n_features (a ValueError, as for PCA).


def noisy_blobs(n_per_class=20, classes=4, informative=3, noise=12, seed=0):
    """Classes separated in a few dimensions, hidden under large-variance noise ones:
    Euclidean kNN does poorly, a learned metric well. The seed draws the samples; the class
    centres are the same for every seed."""
    centres = np.random.default_rng(1234).normal(size=(classes, informative)) * 2.0
    rng = np.random.default_rng(seed)
    y = np.repeat(np.arange(classes), n_per_class)
    X = np.hstack(
        [centres[y] + 0.3 * rng.normal(size=(len(y), informative)),
         4.0 * rng.normal(size=(len(y), noise))]
    )
    return X, y


@parametrize_with_checks([csd.LMNN(n_components=None), csd.LMNN(n_components=1, n_neighbors=1)])
def test_sklearn_compatible(estimator, check):
    check(estimator)


def test_defaults_are_the_papers():
    p = csd.LMNN().get_params()
    assert p == {"n_neighbors": 2, "n_components": 44, "max_iter": 100, "mu": 0.5, "tol": 1e-7}


def test_learned_metric_beats_euclidean_knn():
    X, y = noisy_blobs()
    Xt, yt = noisy_blobs(seed=1)
    knn = KNeighborsClassifier(n_neighbors=1)
    euclid = knn.fit(X, y).score(Xt, yt)
    pipe = make_pipeline(csd.LMNN(n_components=5, max_iter=100), KNeighborsClassifier(n_neighbors=1))
    learned = pipe.fit(X, y).score(Xt, yt)
    assert learned > euclid + 0.2, (euclid, learned)
    lmnn = pipe[0]
    assert lmnn.components_.shape == (5, X.shape[1])
    assert lmnn.loss_ < lmnn.initial_loss_ and 0 < lmnn.n_iter_ <= 100
    np.testing.assert_allclose(lmnn.transform(Xt), Xt @ lmnn.components_.T)


def test_fit_is_deterministic_and_labels_are_arbitrary():
    X, y = noisy_blobs()
    a = csd.LMNN(n_components=4).fit(X, y).components_
    names = np.array(["cat", "dog", "eel", "fox"])[y]
    b = csd.LMNN(n_components=4).fit(X, names).components_
    np.testing.assert_array_equal(a, b)
    # max_iter=0 is the PCA initialisation: orthonormal rows.
    L0 = csd.LMNN(n_components=4, max_iter=0).fit(X, y).components_
    np.testing.assert_allclose(L0 @ L0.T, np.eye(4), atol=1e-10)


def test_grid_search_and_clone():
    X, y = noisy_blobs(n_per_class=12)
    pipe = make_pipeline(csd.LMNN(n_components=4, max_iter=20), KNeighborsClassifier(1))
    gs = GridSearchCV(pipe, {"lmnn__n_neighbors": [1, 2], "lmnn__mu": [0.3, 0.5]}, cv=3)
    gs.fit(X, y)
    assert set(gs.best_params_) == {"lmnn__n_neighbors", "lmnn__mu"}
    assert cross_val_score(pipe, X, y, cv=3).mean() > 0.5
    c = clone(csd.LMNN(n_neighbors=3, mu=0.2))
    assert c.get_params()["n_neighbors"] == 3 and not hasattr(c, "components_")
    c.set_params(n_components=2)
    assert c.n_components == 2


@pytest.mark.parametrize(
    "params, data, exc, match",
    [
        ({}, "one_class", ValueError, "at least 2 classes"),
        ({"n_neighbors": 5}, "blobs", ValueError, "needs at least 6"),
        ({"n_components": 100}, "blobs", ValueError, "outdim = 100 must be between 1"),
        ({"mu": 2.0}, "blobs", ValueError, "mu = 2 must lie in"),
        ({"n_neighbors": 0}, "blobs", ValueError, "n_neighbors must be at least 1"),
        ({"n_neighbors": 1.5}, "blobs", TypeError, "n_neighbors must be an integer"),
        ({"tol": -1.0}, "blobs", ValueError, "grad_tol"),
        ({}, "nan", ValueError, "NaN"),
    ],
)
def test_bad_input_raises(params, data, exc, match):
    X, y = noisy_blobs(n_per_class=5)
    if data == "one_class":
        y = np.zeros_like(y)
    if data == "nan":
        X = X.copy()
        X[3, 2] = np.nan
    with pytest.raises(exc, match=match):
        csd.LMNN(**{"n_components": 4, **params}).fit(X, y)


def test_transform_checks_the_feature_count():
    X, y = noisy_blobs()
    m = csd.LMNN(n_components=3).fit(X, y)
    with pytest.raises(ValueError):
        m.transform(X[:, :5])
