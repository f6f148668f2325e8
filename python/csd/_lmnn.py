"""LMNN as a scikit-learn transformer, on csd's Rust implementation (PAPER.md §4)."""
from __future__ import annotations

from numbers import Real

import numpy as np
from sklearn.base import BaseEstimator, ClassNamePrefixFeaturesOutMixin, TransformerMixin
from sklearn.utils.multiclass import check_classification_targets
from sklearn.utils.validation import check_is_fitted

from . import _csd
from ._checks import count

try:  # scikit-learn >= 1.6
    from sklearn.utils.validation import validate_data as _validate_data
except ImportError:  # pragma: no cover - older scikit-learn

    def _validate_data(estimator, X, y="no_validation", reset=True, **kw):
        return estimator._validate_data(X, y, reset=reset, **kw)


class LMNN(ClassNamePrefixFeaturesOutMixin, TransformerMixin, BaseEstimator):
    """Large Margin Nearest Neighbour metric learning (Weinberger & Saul), as csd's build
    runs it: PCA initialisation, target neighbours fixed in the input space, the plain hinge
    loss ε(L) = μ·pull + (1−μ)·push with every impostor in the margin, minimised by L-BFGS.

    Parameters
    ----------
    n_neighbors : int, default=2
        Target neighbours per sample (``learn.k``). Every class needs at least
        ``n_neighbors + 1`` samples: a smaller class is an error, never a silent decrease.
    n_components : int or None, default=44
        Rows of L, the output dimension (``learn.outdim``); None means n_features. Must not
        exceed n_features.
    max_iter : int, default=100
        L-BFGS iterations (``learn.max_iter``); 0 returns the PCA initialisation.
    mu : float, default=0.5
        Pull weight in [0, 1] (push weight 1 − mu), ``learn.mu``.
    tol : float, default=1e-7
        Stop once the Frobenius norm of the gradient is at most ``tol``.

    Attributes
    ----------
    components_ : ndarray of shape (n_components, n_features)
        The learned L: ``transform(X) = X @ components_.T``, distances ‖L(x − y)‖.
    classes_ : ndarray
        The class labels seen in ``fit``.
    n_iter_ : int
        L-BFGS iterations run.
    loss_, initial_loss_ : float
        ε at the returned L and at the PCA start.
    n_active_triplets_ : int
        Triplets with a positive hinge at the returned L.

    The fit is deterministic and runs with the GIL released; the same data and parameters
    give bit for bit the model ``csd build`` stores (rows in the same order, labels as
    class indices in the same order).
    """

    def __init__(self, n_neighbors=2, n_components=44, max_iter=100, mu=0.5, tol=1e-7):
        self.n_neighbors = n_neighbors
        self.n_components = n_components
        self.max_iter = max_iter
        self.mu = mu
        self.tol = tol

    def _checked_params(self, n_features):
        def real(name, value):
            if isinstance(value, (bool, np.bool_)) or not isinstance(value, Real):
                raise TypeError(f"{name} must be a real number, got {value!r}")
            return float(value)

        k = count("n_neighbors", self.n_neighbors, 1)
        m = n_features if self.n_components is None else count("n_components", self.n_components, 1)
        return k, m, count("max_iter", self.max_iter, 0), real("mu", self.mu), real("tol", self.tol)

    def fit(self, X, y):
        """Learns L from ``X`` (n_samples, n_features) and class labels ``y``."""
        X, y = _validate_data(self, X, y, dtype=np.float64, order="C", y_numeric=False)
        check_classification_targets(y)
        self.classes_, codes = np.unique(y, return_inverse=True)
        if len(self.classes_) < 2:
            raise ValueError(
                f"LMNN needs at least 2 classes, got {len(self.classes_)} class"
            )
        k, m, max_iter, mu, tol = self._checked_params(X.shape[1])
        L, it, loss0, loss, active = _csd.lmnn_fit(
            np.ascontiguousarray(X), codes.astype(np.int64).reshape(-1), k, m, max_iter, mu, tol
        )
        self.components_ = L
        self.n_iter_ = it
        self.initial_loss_ = loss0
        self.loss_ = loss
        self.n_active_triplets_ = active
        self._n_features_out = L.shape[0]
        return self

    def transform(self, X):
        """Maps the rows of ``X`` to the learned space: ``X @ components_.T``."""
        check_is_fitted(self)
        X = _validate_data(self, X, reset=False, dtype=np.float64)
        return X @ self.components_.T

    def __sklearn_tags__(self):
        tags = super().__sklearn_tags__()
        tags.target_tags.required = True
        return tags

    def _more_tags(self):  # scikit-learn < 1.6
        return {"requires_y": True}
