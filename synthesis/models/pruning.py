"""One CART regression tree, sized by cost-complexity pruning with 10-fold cross-validation.

This is paper §5.1, eq. (7)–(12), on scikit-learn's :class:`DecisionTreeRegressor`:

1. grow the tree with squared error and ``min_samples_leaf`` = N_min (the end condition);
2. take its minimal cost-complexity pruning path, α_0 = 0 < α_1 < ... (the sequence of
   pruned trees T_k of eq. 12);
3. for each fold v of a 10-fold split, grow the tree on L - L_v and prune it at every α_k;
   R_CV(T_k) = (1/N) Σ_v Σ_{n ∈ L_v} (y_n - d_v(x_n))² (eq. 9);
4. pick the α_k of least R_CV (ties go to the larger α, the smaller tree) and refit on all
   of L with ``ccp_alpha`` = α_k.

Step 3 prunes each fold's tree along its own weakest-link sequence
(:func:`pruned_predictions`) instead of refitting it once per α: minimal cost-complexity
subtrees are nested, so the predictions are those of ``DecisionTreeRegressor(ccp_alpha=α)``
(a test checks this against scikit-learn) at a tenth of the cost.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray
from sklearn.model_selection import KFold
from sklearn.tree import DecisionTreeRegressor

_TIE = 1e-12


@dataclass(frozen=True, eq=False)
class TreeArrays:
    """A fitted regression tree as plain arrays, each of shape (n_nodes,), and its predictor.

    ``left``/``right`` are child ids (-1 at a leaf), ``feature`` and ``threshold`` the split
    (a sample goes left when its value <= threshold), ``missing_left`` where a NaN value goes
    (scikit-learn's ``missing_go_to_left``), ``value`` the node's mean target. This is
    everything :meth:`DecisionTreeRegressor.predict` uses, so a model file can hold a tree as
    numbers instead of a pickle.
    """

    left: NDArray[np.int64]
    right: NDArray[np.int64]
    feature: NDArray[np.int64]
    threshold: NDArray[np.float64]
    missing_left: NDArray[np.bool_]
    value: NDArray[np.float64]
    n_features: int

    def __post_init__(self) -> None:
        n = self.value.shape[0]
        arrays = (self.left, self.right, self.feature, self.threshold, self.missing_left)
        if n < 1 or any(np.asarray(a).shape != (n,) for a in arrays):
            raise ValueError(f"tree arrays must all have shape (n_nodes,), n_nodes >= 1; got {n}")
        inner = self.left >= 0
        if (
            np.any((self.right >= 0) != inner)
            or np.any(self.left[inner] >= n)
            or np.any(self.right[inner] >= n)
        ):
            raise ValueError("tree arrays: a child id is out of range or a node has one child")
        if np.any(self.left[inner] <= np.flatnonzero(inner)) or np.any(
            self.right[inner] <= np.flatnonzero(inner)
        ):
            raise ValueError("tree arrays: every child must come after its parent")
        if np.any(self.feature[inner] < 0) or np.any(self.feature[inner] >= self.n_features):
            raise ValueError(f"tree arrays: a split feature is outside 0..{self.n_features - 1}")
        if not np.all(np.isfinite(self.value)):
            raise ValueError("tree arrays: node values must be finite")

    @classmethod
    def from_sklearn(cls, tree: DecisionTreeRegressor) -> TreeArrays:
        """The arrays of a fitted single-output :class:`DecisionTreeRegressor`."""
        t = tree.tree_
        n = t.node_count
        missing = getattr(t, "missing_go_to_left", np.zeros(n, dtype=np.uint8))
        return cls(
            np.asarray(t.children_left, dtype=np.int64),
            np.asarray(t.children_right, dtype=np.int64),
            np.asarray(t.feature, dtype=np.int64),
            np.asarray(t.threshold, dtype=np.float64),
            np.asarray(missing, dtype=bool),
            np.asarray(t.value[:, 0, 0], dtype=np.float64),
            int(tree.n_features_in_),
        )

    @property
    def n_leaves(self) -> int:
        """Number of leaves."""
        return int(np.sum(self.left < 0))

    def predict(self, X: NDArray[np.float64]) -> NDArray[np.float64]:
        """Predictions (n,) for samples ``X`` (n, n_features), as scikit-learn routes them."""
        X = np.asarray(X, dtype=np.float64)
        if X.ndim != 2 or X.shape[1] != self.n_features:
            raise ValueError(f"X must have shape (n, {self.n_features}), got {X.shape}")
        node = np.zeros(X.shape[0], dtype=np.int64)
        active = self.left[node] >= 0
        while active.any():
            idx = np.flatnonzero(active)
            cur = node[idx]
            x = X[idx, self.feature[cur]]
            go_left = np.where(np.isnan(x), self.missing_left[cur], x <= self.threshold[cur])
            node[idx] = np.where(go_left, self.left[cur], self.right[cur])
            active[idx] = self.left[node[idx]] >= 0
        return self.value[node]

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready lists."""
        return {
            "left": self.left.tolist(),
            "right": self.right.tolist(),
            "feature": self.feature.tolist(),
            "threshold": self.threshold.tolist(),
            "missing_left": self.missing_left.astype(int).tolist(),
            "value": self.value.tolist(),
            "n_features": self.n_features,
        }

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> TreeArrays:
        """The inverse of :meth:`to_dict`; raises ``ValueError`` on a malformed tree."""
        try:
            return cls(
                np.asarray(data["left"], dtype=np.int64),
                np.asarray(data["right"], dtype=np.int64),
                np.asarray(data["feature"], dtype=np.int64),
                np.asarray(data["threshold"], dtype=np.float64),
                np.asarray(data["missing_left"], dtype=bool),
                np.asarray(data["value"], dtype=np.float64),
                int(data["n_features"]),
            )
        except (KeyError, TypeError) as exc:
            raise ValueError(f"malformed tree: {exc!r}") from None


@dataclass(frozen=True)
class PrunedTree:
    """A fitted, pruned tree (as :class:`TreeArrays`) and what choosing it found."""

    tree: TreeArrays
    alpha: float
    cv_mse: float  # R_CV of the chosen tree (NaN where too few samples to cross-validate)
    n_samples: int

    @property
    def n_leaves(self) -> int:
        """Leaves of the pruned tree."""
        return self.tree.n_leaves

    def predict(self, X: NDArray[np.float64]) -> NDArray[np.float64]:
        """Predicted targets, shape (n,)."""
        return self.tree.predict(X)


def collapse_alphas(tree: DecisionTreeRegressor) -> NDArray[np.float64]:
    """For each node (shape (n_nodes,)), the α at which weakest-link pruning makes it a leaf.

    Leaves get 0; the effective α of a node t is (R(t) - R(T_t)) / (|leaves(T_t)| - 1), with
    R(t) = weighted impurity · n(t)/n, and the sequence repeatedly collapses the nodes of
    least effective α, exactly as scikit-learn's pruning path does.
    """
    t = tree.tree_
    left, right = t.children_left, t.children_right
    n = t.node_count
    r_node = t.impurity * t.weighted_n_node_samples / t.weighted_n_node_samples[0]
    parent = np.full(n, -1)
    for i in range(n):
        if left[i] != -1:
            parent[left[i]] = parent[right[i]] = i
    is_leaf = left == -1
    collapse = np.zeros(n)
    collapsed = is_leaf.copy()
    r_sub = np.where(is_leaf, r_node, 0.0)
    leaves = is_leaf.astype(float)
    # Subtree risk and leaf counts, children before parents (ids grow with depth).
    for i in range(n - 1, -1, -1):
        if not is_leaf[i]:
            r_sub[i] = r_sub[left[i]] + r_sub[right[i]]
            leaves[i] = leaves[left[i]] + leaves[right[i]]
    current = 0.0
    while not collapsed[0]:
        internal = np.flatnonzero(~collapsed)
        g = (r_node[internal] - r_sub[internal]) / np.maximum(leaves[internal] - 1.0, 1.0)
        g_min = float(g.min())
        current = max(current, g_min)
        for i in internal[g <= g_min + _TIE]:
            if collapsed[i]:
                continue
            # Collapse i and everything under it; update the ancestors' risk and leaf count.
            stack = [i]
            while stack:
                j = stack.pop()
                if not collapsed[j]:
                    collapsed[j] = True
                    collapse[j] = current
                    if left[j] != -1:
                        stack += [left[j], right[j]]
            d_r, d_l = r_node[i] - r_sub[i], 1.0 - leaves[i]
            r_sub[i], leaves[i] = r_node[i], 1.0
            a = parent[i]
            while a != -1:
                r_sub[a] += d_r
                leaves[a] += d_l
                a = parent[a]
    return collapse


def pruned_predictions(
    tree: DecisionTreeRegressor, X: NDArray[np.float64], alphas: NDArray[np.float64]
) -> NDArray[np.float64]:
    """Predictions (len(alphas), n) of ``tree`` pruned at each α, for samples ``X`` (n, f).

    Along a root-to-leaf path the collapse α never increases (a node collapses no later than
    its ancestors), so the node answering at α is the first one whose collapse α <= α.
    """
    collapse = collapse_alphas(tree)
    collapse[tree.tree_.children_left == -1] = -1.0  # a leaf always answers
    values = tree.tree_.value[:, 0, 0]
    indicator = tree.decision_path(X).tocsr()  # node ids per sample, ascending = root first
    lengths = np.diff(indicator.indptr)
    depth = int(lengths.max())
    paths = np.empty((X.shape[0], depth), dtype=np.int64)
    for s in range(X.shape[0]):
        nodes = indicator.indices[indicator.indptr[s] : indicator.indptr[s + 1]]
        paths[s, : nodes.shape[0]] = nodes
        paths[s, nodes.shape[0] :] = nodes[-1]
    above = collapse[paths][None, :, :] > np.asarray(alphas)[:, None, None] + _TIE  # (a, n, d)
    answer = np.take_along_axis(paths[None], above.sum(axis=2)[:, :, None], axis=2)[:, :, 0]
    return np.asarray(values[answer])


def fit_pruned_tree(
    X: NDArray[np.float64],
    y: NDArray[np.float64],
    min_samples_leaf: int = 5,
    cv_folds: int = 10,
    max_alphas: int = 30,
    random_state: int = 0,
) -> PrunedTree:
    """Grow, cross-validate the pruning path (eq. 9–12) and refit; see the module docstring."""
    n = int(y.shape[0])
    base = DecisionTreeRegressor(min_samples_leaf=min_samples_leaf, random_state=random_state)
    folds = min(cv_folds, n)
    if n < max(4, 2 * min_samples_leaf) or folds < 2:
        # Too few occurrences to split or cross-validate: one leaf, the mean.
        tree = DecisionTreeRegressor(min_samples_split=max(2, n + 1)).fit(X, y)
        return PrunedTree(TreeArrays.from_sklearn(tree), float("inf"), float("nan"), n)
    alphas = np.unique(base.cost_complexity_pruning_path(X, y).ccp_alphas)
    if alphas.shape[0] > max_alphas:
        idx = np.unique(np.round(np.linspace(0, alphas.shape[0] - 1, max_alphas)).astype(int))
        alphas = alphas[idx]
    sse = np.zeros(alphas.shape[0])
    for train, test in KFold(folds, shuffle=True, random_state=random_state).split(X):
        fold_tree = DecisionTreeRegressor(
            min_samples_leaf=min_samples_leaf, random_state=random_state
        ).fit(X[train], y[train])
        pred = pruned_predictions(fold_tree, X[test], alphas)
        sse += np.sum((pred - y[test][None, :]) ** 2, axis=1)
    r_cv = sse / n
    best = int(np.flatnonzero(r_cv <= r_cv.min() + _TIE)[-1])
    alpha = float(alphas[best])
    tree = DecisionTreeRegressor(
        min_samples_leaf=min_samples_leaf, ccp_alpha=alpha, random_state=random_state
    ).fit(X, y)
    return PrunedTree(TreeArrays.from_sklearn(tree), alpha, float(r_cv[best]), n)
