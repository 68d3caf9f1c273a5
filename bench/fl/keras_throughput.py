"""The authors' autoencoder in Keras on tensorflow-cpu: training throughput (windows/s for
forward + backward + Adam) on random windows, with a fixed number of CPU threads.

Usage: keras_throughput.py [--threads 2] [--windows 8192] [--epochs 4] [--batch 256]
"""
import argparse
import json
import os
import time


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--windows", type=int, default=8192)
    ap.add_argument("--epochs", type=int, default=4)
    ap.add_argument("--batch", type=int, default=256)
    a = ap.parse_args()
    os.environ.setdefault("TF_CPP_MIN_LOG_LEVEL", "2")
    import numpy as np
    import tensorflow as tf
    from tensorflow import keras
    from tensorflow.keras import layers, regularizers

    tf.config.threading.set_intra_op_parallelism_threads(a.threads)
    tf.config.threading.set_inter_op_parallelism_threads(a.threads)
    tf.keras.utils.set_random_seed(0)
    model = keras.Sequential(
        [
            keras.Input((40, 6)),
            layers.LSTM(64, return_sequences=True, kernel_regularizer=regularizers.l2(0.01)),
            layers.Dropout(0.3),
            layers.LSTM(32, return_sequences=True, kernel_regularizer=regularizers.l2(0.01)),
            layers.Dropout(0.3),
            layers.LSTM(64, return_sequences=True, kernel_regularizer=regularizers.l2(0.01)),
            layers.Dropout(0.3),
            layers.TimeDistributed(layers.Dense(6)),
        ]
    )
    model.compile(optimizer=keras.optimizers.Adam(1e-4), loss="mse")
    x = np.random.default_rng(0).uniform(0, 1, (a.windows, 40, 6)).astype("float32")
    model.fit(x, x, batch_size=a.batch, epochs=1, verbose=0)  # warm-up: graph tracing
    start = time.perf_counter()
    model.fit(x, x, batch_size=a.batch, epochs=a.epochs, verbose=0)
    secs = time.perf_counter() - start
    print(json.dumps({"tensorflow": tf.__version__, "threads": a.threads, "windows": a.windows,
                      "epochs": a.epochs, "seconds": secs, "windows_per_s": a.windows * a.epochs / secs}))


if __name__ == "__main__":
    main()
