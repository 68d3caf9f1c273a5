"""The ClientApp: each train or evaluate message becomes one `falltool fl-train-local` call on
this SuperNode's data (node-config `data`, `subject`)."""

from __future__ import annotations

import tempfile
from pathlib import Path

from flwr.app import ConfigRecord, Context, Message, MetricRecord, RecordDict
from flwr.clientapp import ClientApp

from . import falltool

app = ClientApp()

# Run-config keys passed through to fl-train-local as flags of the same name.
TRAINING_FLAGS = (
    "local-epochs",
    "batch-size",
    "learning-rate",
    "seed",
    "l2",
    "lstm-units",
    "latent-units",
    "autoencoder-windows",
)


# Keys of a message's config record that Flower's own strategies send (a stock FedAvg's
# train_config), with the fl-train-local flag each sets; they win over the run config.
MESSAGE_FLAGS = {"lr": "learning-rate", "local-epochs": "local-epochs"}


def node_args(context: Context, config: ConfigRecord | None = None) -> list[str]:
    """--data and --subject from the SuperNode's node-config, and the training flags: the
    message's strategy keys, else the run config's, else fl-train-local's own defaults (the
    paper's, as flower/pyproject.toml), so that any ServerApp sending the autoencoder's arrays
    can drive the node."""
    missing = [k for k in ("data", "subject") if k not in context.node_config]
    if missing:
        raise falltool.FalltoolError(
            "the SuperNode needs --node-config with "
            + " and ".join(f"{k}=…" for k in missing)
            + ' (e.g. --node-config \'data="/path/prep" subject="SA01"\')'
        )
    args = ["--data", str(context.node_config["data"])]
    args += ["--subject", str(context.node_config["subject"])]
    flags = {key: context.run_config[key] for key in TRAINING_FLAGS if key in context.run_config}
    for key, flag in MESSAGE_FLAGS.items():
        if config is not None and key in config:
            flags[flag] = config[key]
    for flag, value in flags.items():
        args += [f"--{flag}", str(value)]
    return args


def client_record(step: dict) -> ConfigRecord:
    """Who answered, for the server's history (Flower only knows node ids)."""
    return ConfigRecord({"subject": step["subject"], "client-index": int(step["client_index"])})


def local_step(msg: Message, context: Context, scratch: Path, extra: list[str]) -> Path:
    """Runs fl-train-local on the message's arrays inside `scratch`; returns its --out."""
    falltool.write_arrays(msg.content["arrays"], scratch / "global")
    config = msg.content["config"]
    server_round = int(config["server-round"]) + int(context.run_config.get("round-offset", 0))
    out = scratch / "out"
    args = ["fl-train-local", *node_args(context, config), "--global", str(scratch / "global")]
    args += ["--round", str(server_round), "--out", str(out), *extra]
    falltool.run(falltool.binary(context), args)
    return out


@app.train()
def train(msg: Message, context: Context) -> Message:
    extra = ["--npy"]
    mu = float(msg.content["config"].get("proximal-mu", 0.0))
    if mu:
        extra += ["--proximal-mu", repr(mu)]
    names = list(msg.content["arrays"].keys())
    with tempfile.TemporaryDirectory(prefix="falltool-flower-") as scratch:
        out = local_step(msg, context, Path(scratch), extra)
        update = falltool.read_json(out / "update.json")
        arrays = falltool.read_arrays(out / "arrays", names)
    metrics = MetricRecord(
        {"num-examples": int(update["num_examples"]), "train-loss": float(update["train_loss"])}
    )
    content = {"arrays": arrays, "metrics": metrics, "client": client_record(update)}
    return Message(RecordDict(content), reply_to=msg)


@app.evaluate()
def evaluate(msg: Message, context: Context) -> Message:
    with tempfile.TemporaryDirectory(prefix="falltool-flower-") as scratch:
        out = local_step(msg, context, Path(scratch), ["--evaluate"])
        result = falltool.read_json(out / "evaluation.json")
    metrics = MetricRecord(
        {
            "num-examples": int(result["num_examples"]),
            "reconstruction-mse": float(result["reconstruction_mse"]),
        }
    )
    content = {"metrics": metrics, "client": client_record(result)}
    return Message(RecordDict(content), reply_to=msg)
