"""Feed-forward neural network classifier in torch (seed §3.5.4.1, §4.4.5).

The seed's network: one hidden layer of 10 hyperbolic-tangent units, one logistic-sigmoid output per
class, trained by backpropagation on PCA scores; it reports the predicted class and a confidence in
percent. Here the hidden sizes, activations, optimiser, epochs, learning rate, weight decay and seed
are configurable; the defaults are the seed's network.

Training is written for a *batch of independent networks* (one per cross-validation fold, each with
its own weights, inputs and training samples): :func:`train_mlp_folds` trains ``F`` networks at once
with batched matrix products. The loss is the sum of the per-fold losses, so each fold's gradient is
exactly its own, and Adam/SGD update every weight element by element; the batched run therefore
reproduces fold-by-fold training (:meth:`MLPClassifier.fit` is the same function with ``F = 1``).
Initial weights depend only on ``seed`` and the layer sizes, and a fold with fewer inputs (PCA may
keep fewer components in one fold) gets the leading rows of the same draw, zero-padded inputs being
inert. Fitted weights are kept as numpy arrays, so the estimator is skops-serialisable without torch.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Annotated, Literal

import numpy as np
from sklearn.base import BaseEstimator, ClassifierMixin
from sklearn.utils.multiclass import unique_labels
from sklearn.utils.validation import check_array, check_is_fitted, check_X_y

from sensorbot.registry import CLASSIFIER
from sensorbot.registry.declare import Doc, Ge, Gt, declared

Activation = Literal["tanh", "relu", "logistic"]
Output = Literal["sigmoid", "softmax"]
Optimizer = Literal["adam", "sgd"]


@dataclass
class MLPSettings:
    """Network and training settings shared by the single and the batched trainer."""

    hidden_sizes: tuple[int, ...] = (10,)
    activation: Activation = "tanh"
    output: Output = "sigmoid"
    optimizer: Optimizer = "adam"
    epochs: int = 500
    learning_rate: float = 0.01
    weight_decay: float = 0.0
    momentum: float = 0.9
    standardize: bool = True
    seed: int = 0


@dataclass
class MLPWeights:
    """Weights of ``F`` networks: ``coefs[l]`` is ``(F, in_l, out_l)``, ``intercepts[l]`` ``(F, out_l)``.

    ``x_mean``/``x_scale`` ``(F, d)`` standardise the inputs of each network (fold).
    """

    coefs: list[np.ndarray]
    intercepts: list[np.ndarray]
    x_mean: np.ndarray
    x_scale: np.ndarray


def _numpy_activation(name: str, z: np.ndarray) -> np.ndarray:
    if name == "tanh":
        return np.tanh(z)
    if name == "relu":
        return np.maximum(z, 0.0)
    return 0.5 * (1.0 + np.tanh(0.5 * z))


def mlp_logits(weights: MLPWeights, activation: str, X: np.ndarray) -> np.ndarray:
    """Output pre-activations ``(F, m, classes)`` of the ``F`` networks for inputs ``X`` ``(F, m, d)``."""
    h = (X - weights.x_mean[:, None, :]) / weights.x_scale[:, None, :]
    for W, b in zip(weights.coefs[:-1], weights.intercepts[:-1], strict=True):
        h = _numpy_activation(activation, h @ W + b[:, None, :])
    return h @ weights.coefs[-1] + weights.intercepts[-1][:, None, :]


def output_probabilities(logits: np.ndarray, output: str) -> np.ndarray:
    """Class probabilities from output pre-activations.

    Sigmoid outputs (one logistic unit per class, the seed's network) are rescaled to sum to one per
    spectrum; softmax outputs already do.
    """
    if output == "softmax":
        shifted = logits - logits.max(axis=-1, keepdims=True)
        e = np.exp(shifted)
        return e / e.sum(axis=-1, keepdims=True)
    activations = 0.5 * (1.0 + np.tanh(0.5 * logits))
    total = activations.sum(axis=-1, keepdims=True)
    return activations / np.maximum(total, np.finfo(float).tiny)


def initial_weights(
    n_inputs: np.ndarray, d_max: int, n_classes: int, settings: MLPSettings
) -> tuple[list[np.ndarray], list[np.ndarray]]:
    """Uniform(±1/√fan_in) weights (torch's default bound) from streams seeded by (seed, layer).

    A network with ``n_inputs[f] < d_max`` inputs gets the first ``n_inputs[f]`` rows of the same
    row-major draw (numpy streams are sequential), i.e. exactly what a run with ``d = n_inputs[f]``
    draws; its remaining rows are zero.
    """
    sizes = [d_max, *settings.hidden_sizes, n_classes]
    coefs, intercepts = [], []
    for layer, (fan_in, fan_out) in enumerate(zip(sizes[:-1], sizes[1:], strict=True)):
        raw_w = np.random.default_rng([settings.seed, layer, 0]).uniform(-1.0, 1.0, (fan_in, fan_out))
        raw_b = np.random.default_rng([settings.seed, layer, 1]).uniform(-1.0, 1.0, fan_out)
        fans = n_inputs.astype(np.float64) if layer == 0 else np.full(n_inputs.size, float(fan_in))
        bound = 1.0 / np.sqrt(fans)
        W = raw_w[None] * bound[:, None, None]
        if layer == 0:
            W = W * (np.arange(fan_in)[None, :] < n_inputs[:, None])[..., None]
        coefs.append(W)
        intercepts.append(raw_b[None] * bound[:, None])
    return coefs, intercepts


def train_mlp_folds(
    X: np.ndarray,
    targets: np.ndarray,
    sample_mask: np.ndarray,
    n_inputs: np.ndarray,
    settings: MLPSettings,
) -> MLPWeights:
    """Train ``F`` independent networks at once (full-batch backpropagation, float64).

    ``X`` ``(F, n, d)`` training inputs (rows beyond a fold's samples and columns beyond its
    ``n_inputs`` are padding), ``targets`` ``(F, n, classes)`` one-hot, ``sample_mask`` ``(F, n)``
    marks real samples. Each fold minimises the mean loss over its own samples: binary cross-entropy
    per sigmoid output (averaged over outputs), or cross-entropy for softmax outputs.
    """
    import torch

    F, n, d = X.shape
    n_classes = targets.shape[2]
    weight = sample_mask / sample_mask.sum(axis=1, keepdims=True)
    x_mean = np.zeros((F, d))
    x_scale = np.ones((F, d))
    if settings.standardize:
        x_mean = np.einsum("fn,fnd->fd", weight, X)
        var = np.einsum("fn,fnd->fd", weight, (X - x_mean[:, None, :]) ** 2)
        x_scale = np.sqrt(var)
        x_scale[x_scale <= 1e-12 * np.maximum(np.abs(x_mean), 1.0)] = 1.0
    inputs = np.where(sample_mask[..., None], (X - x_mean[:, None, :]) / x_scale[:, None, :], 0.0)
    coefs, intercepts = initial_weights(n_inputs, d, n_classes, settings)

    params = [torch.tensor(a, dtype=torch.float64) for a in (*coefs, *intercepts)]
    n_layers = len(coefs)
    Ws, bs = params[:n_layers], params[n_layers:]
    x = torch.from_numpy(inputs)
    t = torch.from_numpy(targets.astype(np.float64))
    w = torch.from_numpy(weight)
    if settings.optimizer == "adam":
        # The per-tensor (non-foreach) update is faster for a handful of small tensors.
        opt = torch.optim.Adam(params, lr=settings.learning_rate, weight_decay=settings.weight_decay, foreach=False)
    else:
        opt = torch.optim.SGD(
            params,
            lr=settings.learning_rate,
            momentum=settings.momentum,
            weight_decay=settings.weight_decay,
            foreach=False,
        )
    # The tensors are tiny: intra-op threads cost far more in synchronisation than they save.
    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    try:
        _train(x, t, w, Ws, bs, settings.activation, opt, settings)
    finally:
        torch.set_num_threads(threads)
    with torch.no_grad():
        trained = [p.detach().numpy().copy() for p in params]
    return MLPWeights(trained[:n_layers], trained[n_layers:], x_mean, x_scale)


def _train(x, t, w, Ws, bs, activation: str, opt, settings: MLPSettings) -> None:  # noqa: ANN001 - tensors
    """Full-batch epochs with hand-written backpropagation (no autograd graph).

    The gradients are the textbook ones of the per-fold mean loss (sigmoid + binary cross-entropy, or
    softmax + cross-entropy: ``dL/dlogits = w (p − t)``, divided by the number of outputs for the
    averaged binary cross-entropy). Written out because autograd's graph bookkeeping costs ~20 % of an
    epoch on these small tensors; tests/classification/test_mlp.py checks training against torch
    autograd on the same losses.
    """
    import torch

    scale = (w / t.shape[-1])[..., None] if settings.output == "sigmoid" else w[..., None]
    x_t = x.transpose(1, 2).contiguous()
    for _ in range(settings.epochs):
        with torch.no_grad():
            hidden = [x]
            h = x
            for W, b in zip(Ws[:-1], bs[:-1], strict=True):
                z = torch.baddbmm(b[:, None, :], h, W)
                if activation == "tanh":
                    # tanh z = 2σ(2z) − 1 exactly; torch's float64 tanh is not vectorised on CPU and
                    # took 40 % of an epoch, the sigmoid form is ~10× faster
                    h = 2.0 * torch.sigmoid(2.0 * z) - 1.0
                elif activation == "logistic":
                    h = torch.sigmoid(z)
                else:
                    h = torch.relu(z)
                hidden.append(h)
            logits = torch.baddbmm(bs[-1][:, None, :], h, Ws[-1])
            probs = torch.sigmoid(logits) if settings.output == "sigmoid" else torch.softmax(logits, dim=-1)
            g = (probs - t) * scale
            for layer in range(len(Ws) - 1, -1, -1):
                a = hidden[layer]
                Ws[layer].grad = torch.bmm(x_t if layer == 0 else a.transpose(1, 2), g)
                bs[layer].grad = g.sum(dim=1)
                if layer:
                    g = torch.bmm(g, Ws[layer].transpose(1, 2))
                    if activation == "tanh":
                        g = g * (1.0 - a * a)
                    elif activation == "logistic":
                        g = g * a * (1.0 - a)
                    else:
                        g = g * (a > 0)
        opt.step()


@CLASSIFIER.register("mlp")
@declared
class MLPClassifier(ClassifierMixin, BaseEstimator):
    """Torch multilayer perceptron; defaults are the seed's network (10 tanh hidden units, sigmoid outputs).

    Parameters: ``hidden_sizes`` (units per hidden layer), ``activation`` of the hidden layers,
    ``output`` (``sigmoid``: one logistic unit per class, the seed; ``softmax``), ``optimizer``
    (``adam`` or ``sgd`` with ``momentum``), ``epochs`` of full-batch training, ``learning_rate``,
    ``weight_decay`` (L2), ``standardize`` (inputs to zero mean / unit variance on the training
    set) and ``seed`` (initial weights). ``predict_proba`` gives class probabilities (the seed's
    confidence in percent is 100 × that of the predicted class); :meth:`output_activations` the raw
    output units.
    """

    hidden_sizes: Annotated[list[Annotated[int, Ge(1)]], Doc("units per hidden layer")] = field(
        default_factory=lambda: [10]
    )
    activation: Activation = "tanh"
    output: Annotated[Output, Doc("sigmoid: one logistic unit per class; softmax: one distribution")] = "sigmoid"
    optimizer: Annotated[Optimizer, Doc("sgd uses momentum")] = "adam"
    epochs: Annotated[int, Ge(1), Doc("full-batch training epochs")] = 500
    learning_rate: Annotated[float, Gt(0)] = 0.01
    weight_decay: Annotated[float, Ge(0), Doc("L2 penalty")] = 0.0
    momentum: Annotated[float, Doc("SGD momentum (optimizer sgd only)")] = 0.9
    standardize: Annotated[bool, Doc("scale inputs to zero mean and unit variance")] = True
    seed: Annotated[int, Doc("seed of the initial weights")] = 0

    def settings(self) -> MLPSettings:
        return MLPSettings(
            hidden_sizes=tuple(int(h) for h in self.hidden_sizes),
            activation=self.activation,
            output=self.output,
            optimizer=self.optimizer,
            epochs=self.epochs,
            learning_rate=self.learning_rate,
            weight_decay=self.weight_decay,
            momentum=self.momentum,
            standardize=self.standardize,
            seed=self.seed,
        )

    def fit(self, X: np.ndarray, y: np.ndarray) -> MLPClassifier:
        X, y = check_X_y(X, y, dtype=np.float64)
        self.classes_ = unique_labels(y)
        targets = (y[:, None] == self.classes_[None, :]).astype(np.float64)
        weights = train_mlp_folds(
            X[None], targets[None], np.ones((1, X.shape[0]), dtype=bool), np.array([X.shape[1]]), self.settings()
        )
        self.set_weights(weights, 0)
        self.n_features_in_ = X.shape[1]
        return self

    def set_weights(self, weights: MLPWeights, fold: int, n_inputs: int | None = None) -> None:
        """Adopt the weights of network ``fold`` of a batched run (its first ``n_inputs`` inputs)."""
        d = weights.coefs[0].shape[1] if n_inputs is None else n_inputs
        self.coefs_ = [np.ascontiguousarray(W[fold]) for W in weights.coefs]
        self.coefs_[0] = np.ascontiguousarray(self.coefs_[0][:d])
        self.intercepts_ = [np.ascontiguousarray(b[fold]) for b in weights.intercepts]
        self.x_mean_ = np.ascontiguousarray(weights.x_mean[fold, :d])
        self.x_scale_ = np.ascontiguousarray(weights.x_scale[fold, :d])

    def weights(self) -> MLPWeights:
        check_is_fitted(self, "coefs_")
        return MLPWeights(
            [W[None] for W in self.coefs_], [b[None] for b in self.intercepts_], self.x_mean_[None], self.x_scale_[None]
        )

    def _logits(self, X: np.ndarray) -> np.ndarray:
        check_is_fitted(self, "coefs_")
        X = check_array(X, dtype=np.float64)
        if X.shape[1] != self.x_mean_.size:
            raise ValueError(f"mlp: fitted on {self.x_mean_.size} features, got {X.shape[1]}")
        return mlp_logits(self.weights(), self.activation, X[None])[0]

    def output_activations(self, X: np.ndarray) -> np.ndarray:
        """The raw output-unit activations (sigmoid or softmax), ``(n, n_classes)``."""
        logits = self._logits(X)
        if self.output == "softmax":
            return output_probabilities(logits, "softmax")
        return 0.5 * (1.0 + np.tanh(0.5 * logits))

    def predict_proba(self, X: np.ndarray) -> np.ndarray:
        return output_probabilities(self._logits(X), self.output)

    def predict(self, X: np.ndarray) -> np.ndarray:
        return self.classes_[np.argmax(self._logits(X), axis=1)]
