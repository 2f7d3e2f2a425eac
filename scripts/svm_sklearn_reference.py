#!/usr/bin/env python3
"""Reference values for tests/svm.rs from scikit-learn's SVC (LIBSVM).

Builds a small deterministic data set with exact IEEE arithmetic only (integer modular
sequences, +, -, *, /), so tests/svm.rs rebuilds it bit for bit without any data file,
fits SVC(kernel="rbf", C=1.0, gamma="scale") on a binary and a 3-class labelling and
prints the numbers that the Rust test hard-codes; and binary fits on the first 400 (C = 1000)
and 1000 (C = 100) points of the same sequence, long enough for LIBSVM's shrinking to act.

Usage:  python3 scripts/svm_sklearn_reference.py
"""
import numpy as np
import sklearn
from sklearn.svm import SVC

N = 60
LONG = [(400, 1000.0), (1000, 100.0)]


def frac(i, a, b, m):
    """((a*i + b) mod m) / m, a deterministic value in [0, 1)."""
    return ((a * i + b) % m) / m


def dataset(n=N):
    xs, yb, y3 = [], [], []
    for i in range(n):
        x0 = 4.0 * frac(i, 37, 11, 61) - 2.0
        x1 = 4.0 * frac(i, 53, 7, 67) - 2.0
        x2 = 4.0 * frac(i, 29, 3, 59) - 2.0
        noise = frac(i, 71, 5, 13) - 0.5
        xs.append([x0, x1, x2])
        # binary: a curved boundary with label noise near it
        yb.append(1 if x0 * x0 + x1 - 0.5 * x2 + noise > 1.0 else 0)
        # three classes: bands of a second score
        s = x0 + 0.8 * x1 * x2 + noise
        y3.append(0 if s < -0.7 else (1 if s < 0.9 else 2))
    return np.array(xs), np.array(yb), np.array(y3)


# Query points (not in the training set): also exact arithmetic.
def queries():
    return np.array([[-1.5 + 0.75 * k, 1.0 - 0.5 * k, 0.25 * k - 0.5] for k in range(5)])


def show(name, values, fmt="{:.12e}"):
    print(f"{name} = [" + ", ".join(fmt.format(v) for v in values) + "]")


def main():
    X, yb, y3 = dataset()
    Q = queries()
    print(f"# scikit-learn {sklearn.__version__}, numpy {np.__version__}")
    print(f"# X.var() = {X.var():.17e}, gamma(scale) = {1.0 / (X.shape[1] * X.var()):.17e}")
    print(f"# class counts binary {np.bincount(yb).tolist()}, 3-class {np.bincount(y3).tolist()}")

    clf = SVC(kernel="rbf", C=1.0, gamma="scale").fit(X, yb)
    print("## binary")
    print(f"n_support = {clf.n_support_.tolist()}  n_iter = {clf.n_iter_.tolist()}")
    # LIBSVM's rho; sklearn stores intercept_ = +rho for two classes.
    show("rho", -clf._intercept_)
    print(f"support = {clf.support_.tolist()}")
    show("decision_train", clf.decision_function(X))
    show("decision_query", clf.decision_function(Q))
    print(f"predict_query = {clf.predict(Q).tolist()}")

    clf3 = SVC(kernel="rbf", C=1.0, gamma="scale", decision_function_shape="ovo").fit(X, y3)
    print("## three classes (ovo)")
    print(f"n_support = {clf3.n_support_.tolist()}  n_iter = {clf3.n_iter_.tolist()}")
    show("rho", -clf3._intercept_)
    print(f"predict_train = {clf3.predict(X).tolist()}")
    show("decision_query_ovo", clf3.decision_function(Q).ravel())
    print(f"predict_query = {clf3.predict(Q).tolist()}")

    # Long enough for LIBSVM's shrinking to act (it runs every min(l, 1000) iterations); the
    # second fit has many variables at the upper bound.
    for long_n, long_c in LONG:
        Xl, ybl, _ = dataset(long_n)
        clfl = SVC(kernel="rbf", C=long_c, gamma="scale").fit(Xl, ybl)
        print(f"## binary, {long_n} points, C = {long_c}")
        print(f"n_support = {clfl.n_support_.tolist()}  n_iter = {clfl.n_iter_.tolist()}")
        show("rho", -clfl._intercept_)
        show("decision_query", clfl.decision_function(Q))


if __name__ == "__main__":
    main()
