"""How well do an autoencoder's latents separate falls? (the CL classifier diagnosis in BENCHMARKS.md)

Usage: latent_separability.py PREP_DIR [--keras-epochs N] [--windows 3000] MODEL_DIR...
(needs numpy, pyarrow and safetensors; tensorflow-cpu for --keras-epochs)

For each falltool model folder (fl-sim's OUT/model), re-implements the encoder in numpy from
autoencoder.safetensors, encodes 3,000 seeded windows of the labelled set L of PREP_DIR
(sisfall-prep output) and fits two linear probes on the standardised flattened latents:
ridge least squares (fall recall among its top-k scores, k = number of falls) and logistic
regression (recall at 0.5), both on the probe's own training windows. With --keras-epochs N it
also trains the authors' autoencoder in Keras (tensorflow-cpu, centralised on the D_train ADL
windows, N epochs) and probes its encoder the same way: with --keras-loop fit by
`compile`/`fit`, which adds the kernels' declared l2(0.01) to the loss, or with --keras-loop
tape as the authors' code trains (`fl_fall/client_app.py`, `centeralize.py`): a
`tf.GradientTape` loop on the MSE alone, so the declared L2 never reaches the gradient.
"""
import argparse
import json
from pathlib import Path

import numpy as np
import pyarrow.compute as pc
import pyarrow.parquet as pq
from safetensors.numpy import load_file


def sigmoid(z):
    return 1.0 / (1.0 + np.exp(-z))


def lstm(x, w_ih, w_hh, b):
    """Full-sequence LSTM, gates i, f, o, g (falltool's layout), zero initial state."""
    batch, steps, _ = x.shape
    h_units = w_hh.shape[1]
    h = np.zeros((batch, h_units), np.float32)
    c = h.copy()
    out = []
    for t in range(steps):
        z = x[:, t] @ w_ih.T + h @ w_hh.T + b
        i, f, o = (sigmoid(z[:, k * h_units : (k + 1) * h_units]) for k in range(3))
        g = np.tanh(z[:, 3 * h_units :])
        c = f * c + i * g
        h = o * np.tanh(c)
        out.append(h)
    return np.stack(out, 1)


def falltool_latents(model_dir, x):
    w = load_file(Path(model_dir) / "autoencoder.safetensors")
    h = lstm(x, w["lstm0.w_ih"], w["lstm0.w_hh"], w["lstm0.b"])
    return lstm(h, w["lstm1.w_ih"], w["lstm1.w_hh"], w["lstm1.b"])


def keras_latents(windows, train_x, x, epochs, loop):
    import tensorflow as tf
    from tensorflow import keras
    from tensorflow.keras import layers, regularizers

    tf.config.threading.set_intra_op_parallelism_threads(2)
    tf.config.threading.set_inter_op_parallelism_threads(2)
    tf.keras.utils.set_random_seed(0)
    l2 = regularizers.l2(0.01)
    model = keras.Sequential(
        [
            keras.Input((windows, 6)),
            layers.LSTM(64, return_sequences=True, kernel_regularizer=l2),
            layers.Dropout(0.3),
            layers.LSTM(32, return_sequences=True, kernel_regularizer=l2),
            layers.Dropout(0.3),
            layers.LSTM(64, return_sequences=True, kernel_regularizer=l2),
            layers.Dropout(0.3),
            layers.TimeDistributed(layers.Dense(6)),
        ]
    )
    if loop == "fit":
        model.compile(optimizer=keras.optimizers.Adam(1e-4), loss="mse")
        hist = model.fit(train_x, train_x, batch_size=256, epochs=epochs, verbose=0, shuffle=True)
        loss = hist.history["loss"][-1]
    else:
        optimizer = keras.optimizers.Adam(1e-4)
        mse = keras.losses.MeanSquaredError()

        @tf.function
        def step(batch):
            with tf.GradientTape() as tape:
                loss = mse(batch, model(batch, training=True))
            grads = tape.gradient(loss, model.trainable_variables)
            optimizer.apply_gradients(zip(grads, model.trainable_variables))
            return loss

        data = tf.data.Dataset.from_tensor_slices(train_x.astype(np.float32))
        for _ in range(epochs):
            losses = [float(step(b)) for b in data.shuffle(60000, seed=0).batch(256)]
        loss = float(np.mean(losses))
    encoder = keras.Model(model.inputs, model.layers[2].output)
    return encoder.predict(x, batch_size=1024, verbose=0), loss


def probes(latents, y):
    f = latents.reshape(len(latents), -1).astype(np.float64)
    f = (f - f.mean(0)) / (f.std(0) + 1e-6)
    a = np.c_[f, np.ones(len(f))]
    w = np.linalg.solve(a.T @ a + np.eye(a.shape[1]), a.T @ (2.0 * y - 1))
    scores = a @ w
    top = scores >= np.sort(scores)[-int(y.sum())]
    ridge = (top & (y == 1)).sum() / y.sum()
    wl, bl = np.zeros(f.shape[1]), 0.0
    for _ in range(300):
        g = sigmoid(f @ wl + bl) - y
        wl -= 0.5 * (f.T @ g) / len(y)
        bl -= 0.5 * g.mean()
    pred = sigmoid(f @ wl + bl) > 0.5
    logistic = (pred & (y == 1)).sum() / y.sum()
    return {"ridge_topk_recall": round(float(ridge), 3), "logistic_recall": round(float(logistic), 3),
            "mean_abs_latent": round(float(np.abs(latents).mean()), 4)}


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("prep")
    ap.add_argument("models", nargs="*")
    ap.add_argument("--keras-epochs", type=int, default=0)
    ap.add_argument("--keras-loop", choices=["fit", "tape"], default="tape")
    # Fewer when L has fewer (bench/smoke.sh's two-subject subset).
    ap.add_argument("--windows", type=int, default=3000)
    a = ap.parse_args()
    table = pq.read_table(Path(a.prep) / "windows.parquet", columns=["split", "label", "window"])
    # sisfall-prep writes string_view columns, which arrow's comparison kernels do not take.
    table = table.set_column(0, "split", table["split"].cast("string"))

    def windows(rows):
        flat = rows.column("window").combine_chunks().flatten().to_numpy()
        return flat.reshape(rows.num_rows, -1, 6)

    labeled = table.filter(pc.equal(table["split"], "labeled"))
    n = min(a.windows, labeled.num_rows)
    pick = labeled.take(np.random.default_rng(0).choice(labeled.num_rows, n, replace=False))
    x, y = windows(pick), pick.column("label").to_numpy().astype(np.float64)
    for m in a.models:
        print(json.dumps({"model": m, **probes(falltool_latents(m, x), y)}))
    if a.keras_epochs:
        adl = pc.and_(pc.equal(table["split"], "d_train"), pc.equal(table["label"], 0))
        z, loss = keras_latents(x.shape[1], windows(table.filter(adl)), x, a.keras_epochs, a.keras_loop)
        name = f"keras cl ({a.keras_loop}), {a.keras_epochs} epochs"
        print(json.dumps({"model": name, "train_loss": round(float(loss), 5), **probes(z, y)}))


if __name__ == "__main__":
    main()
