"""The torch MLP: hand-written backpropagation against torch autograd; the seed's default network."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from sensorbot.registry import CLASSIFIER, build
from sensorbot.spectra.classifiers.mlp import MLPSettings, initial_weights, train_mlp_folds


def autograd_training(X, targets, mask, n_inputs, settings: MLPSettings) -> list[np.ndarray]:
    """Oracle: the same per-fold mean losses minimised with torch autograd and torch.nn.functional losses."""
    weight = mask / mask.sum(axis=1, keepdims=True)
    mean = np.einsum("fn,fnd->fd", weight, X)
    scale = np.sqrt(np.einsum("fn,fnd->fd", weight, (X - mean[:, None]) ** 2))
    scale[scale <= 1e-12] = 1.0
    x = torch.from_numpy(np.where(mask[..., None], (X - mean[:, None]) / scale[:, None], 0.0))
    coefs, intercepts = initial_weights(n_inputs, X.shape[2], targets.shape[2], settings)
    params = [torch.tensor(a, requires_grad=True) for a in (*coefs, *intercepts)]
    Ws, bs = params[: len(coefs)], params[len(coefs) :]
    act = {"tanh": torch.tanh, "relu": torch.relu, "logistic": torch.sigmoid}[settings.activation]
    opt = torch.optim.Adam(params, lr=settings.learning_rate, weight_decay=settings.weight_decay, foreach=False)
    t, w = torch.from_numpy(targets), torch.from_numpy(weight)
    for _ in range(settings.epochs):
        opt.zero_grad()
        h = x
        for W, b in zip(Ws[:-1], bs[:-1], strict=True):
            h = act(h @ W + b[:, None])
        logits = h @ Ws[-1] + bs[-1][:, None]
        if settings.output == "sigmoid":
            per = torch.nn.functional.binary_cross_entropy_with_logits(logits, t, reduction="none").mean(-1)
        else:
            per = torch.nn.functional.cross_entropy(logits.transpose(1, 2), t.argmax(-1), reduction="none")
        (per * w).sum().backward()
        opt.step()
    return [p.detach().numpy() for p in params]


@pytest.mark.parametrize(
    ("activation", "output", "hidden"),
    [("tanh", "sigmoid", (10,)), ("logistic", "softmax", (6, 5)), ("relu", "sigmoid", (7,))],
)
def test_hand_written_backprop_equals_autograd(activation: str, output: str, hidden: tuple[int, ...]) -> None:
    rng = np.random.default_rng(0)
    F, n, d, c = 4, 20, 5, 3
    X = rng.normal(size=(F, n, d))
    targets = np.eye(c)[rng.integers(0, c, (F, n))]
    mask = np.ones((F, n), dtype=bool)
    mask[1, -4:] = False  # a fold with fewer training spectra (padding rows)
    n_inputs = np.array([5, 3, 5, 4])  # folds with fewer inputs (padding columns)
    for f in range(F):
        X[f, :, n_inputs[f] :] = 0.0
    settings = MLPSettings(hidden_sizes=hidden, activation=activation, output=output, epochs=40, weight_decay=0.01)
    ours = train_mlp_folds(X, targets, mask, n_inputs, settings)
    oracle = autograd_training(X, targets, mask, n_inputs, settings)
    for mine, theirs in zip([*ours.coefs, *ours.intercepts], oracle, strict=True):
        np.testing.assert_allclose(mine, theirs, rtol=1e-8, atol=1e-10)


def test_seed_default_network() -> None:
    mlp = build(CLASSIFIER, "mlp")
    assert mlp.hidden_sizes == [10] and mlp.activation == "tanh" and mlp.output == "sigmoid"
    rng = np.random.default_rng(1)
    X = rng.normal(size=(60, 4))
    y = np.where(X[:, 0] + X[:, 1] > 0, "a", "b")
    mlp.fit(X, y)
    assert [W.shape for W in mlp.coefs_] == [(4, 10), (10, 2)]
    assert np.mean(mlp.predict(X) == y) > 0.9
    activations = mlp.output_activations(X)
    assert ((activations > 0) & (activations < 1)).all()  # one logistic unit per class
    np.testing.assert_allclose(mlp.predict_proba(X).sum(axis=1), 1.0)
