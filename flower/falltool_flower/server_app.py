"""The ServerApp: a stock Flower strategy over falltool's autoencoder weights, the global
weights of every round saved as falltool reads them (a folder of NAME.npy per round)."""

from __future__ import annotations

import json
import shutil
import time
from datetime import datetime, timezone
from logging import INFO, WARNING
from pathlib import Path

import flwr
from flwr.app import ArrayRecord, ConfigRecord, Context, Message
from flwr.serverapp import Grid, ServerApp
from flwr.serverapp import strategy as flower_strategies
from flwr.supercore import log

from . import falltool

app = ServerApp()

# Marks an output folder as this app's, so that force = true only ever replaces our own.
RUN_FILE = "run.json"
FORMAT = "falltool-flower-run/1"


class Recording:
    """Mixed into a Flower strategy: notes, per round, which nodes replied and which failed
    (and why) before the strategy aggregates, so that history.json shows what Flower did."""

    def __init__(self, *args, **kwargs):
        super().__init__(*args, **kwargs)
        self.history: dict[int, dict] = {}

    def _note(self, server_round: int, phase: str, replies: list[Message]) -> None:
        clients, failed = [], []
        for reply in replies:
            node = reply.metadata.src_node_id
            if reply.has_error():
                failed.append({"node_id": node, "reason": reply.error.reason})
                log(WARNING, "round %s %s: node %s failed: %s", server_round, phase, node,
                    reply.error.reason)
                continue
            entry = {"node_id": node}
            if "client" in reply.content.config_records:
                entry.update(reply.content.config_records["client"])
            for record in reply.content.metric_records.values():
                entry.update(record)
            clients.append(entry)
        clients.sort(key=lambda c: (str(c.get("subject", "")), c["node_id"]))
        entry = self.history.setdefault(server_round, {"round": server_round})
        entry[phase] = {"clients": clients, "failed": failed}

    def aggregate_train(self, server_round, replies):
        replies = list(replies)
        self._note(server_round, "train", replies)
        failed = self.history[server_round]["train"]["failed"]
        if failed and not self.history[server_round]["train"]["clients"]:
            # Flower would keep the old weights and go on; a run in which nobody can train
            # (weights of another architecture, no client data) should stop and say why.
            reasons = "; ".join(f"node {f['node_id']}: {f['reason']}" for f in failed)
            raise RuntimeError(f"round {server_round}: every client failed: {reasons}")
        return super().aggregate_train(server_round, replies)

    def aggregate_evaluate(self, server_round, replies):
        replies = list(replies)
        self._note(server_round, "evaluate", replies)
        return super().aggregate_evaluate(server_round, replies)


def make_strategy(cfg) -> flower_strategies.Strategy:
    """The run config's `strategy`, one of Flower's, with its knobs from the run config."""
    common = {
        "fraction_train": float(cfg["fraction-train"]),
        "fraction_evaluate": float(cfg["fraction-evaluate"]),
        "min_train_nodes": int(cfg["min-nodes"]),
        "min_evaluate_nodes": int(cfg["min-nodes"]) if float(cfg["fraction-evaluate"]) else 0,
        "min_available_nodes": int(cfg["min-nodes"]),
    }
    adaptive = {
        "eta": float(cfg["server-eta"]),
        "eta_l": float(cfg["server-eta-l"]),
        "tau": float(cfg["server-tau"]),
    }
    choices = {
        "fedavg": (flower_strategies.FedAvg, {}),
        "fedprox": (flower_strategies.FedProx, {"proximal_mu": float(cfg["proximal-mu"])}),
        "fedadam": (flower_strategies.FedAdam, adaptive),
        "fedyogi": (flower_strategies.FedYogi, adaptive),
        "fedadagrad": (flower_strategies.FedAdagrad, adaptive),
        "fedavgm": (
            flower_strategies.FedAvgM,
            {
                "server_learning_rate": float(cfg["server-learning-rate"]),
                "server_momentum": float(cfg["server-momentum"]),
            },
        ),
        "fedmedian": (flower_strategies.FedMedian, {}),
        "fedtrimmedavg": (flower_strategies.FedTrimmedAvg, {"beta": float(cfg["trim-beta"])}),
    }
    name = str(cfg["strategy"]).lower()
    if name not in choices:
        raise ValueError(f"strategy {name!r}: expected one of {', '.join(choices)}")
    cls, extra = choices[name]
    recording = type(f"Recording{cls.__name__}", (Recording, cls), {})
    return recording(**common, **extra)


def staging_folder(out: Path, force: bool, run_id: int) -> Path:
    """A fresh folder beside `out` that becomes `out` when the run ends; refuses to replace an
    `out` that is not one of this app's runs."""
    if out.exists():
        if not force:
            raise FileExistsError(f"{out} exists (set force = true to replace it)")
        marker = out / RUN_FILE
        if not marker.is_file() or json.loads(marker.read_text()).get("format") != FORMAT:
            raise FileExistsError(f"{out} exists and is not a falltool Flower run; not replacing it")
    out.parent.mkdir(parents=True, exist_ok=True)
    staging = out.parent / f".{out.name}.falltool-flower-{run_id}"
    shutil.rmtree(staging, ignore_errors=True)
    staging.mkdir()
    return staging


def keep_completed_rounds(staging: Path, out: Path, run_id: int) -> None:
    """After a failed run: the rounds that finished go to OUT.incomplete-RUN (never to OUT), so
    the federation can go on from the last one; with none, nothing is left behind."""
    rounds = sorted((staging / "rounds").glob("[0-9][0-9][0-9]"))
    if len(rounds) < 2:
        shutil.rmtree(staging, ignore_errors=True)
        return
    kept = out.with_name(f"{out.name}.incomplete-{run_id}")
    staging.rename(kept)
    log(WARNING, "the run failed after round %s; its global weights are in %s (start a new "
        "run from them with initial-arrays)", rounds[-1].name, kept / "rounds" / rounds[-1].name)


def save_arrays(arrays: ArrayRecord, folder: Path) -> None:
    """The round's global weights as NAME.npy, written to a temporary folder and renamed."""
    partial = folder.with_name(folder.name + ".partial")
    falltool.write_arrays(arrays, partial)
    partial.rename(folder)


def write_json(path: Path, value) -> None:
    partial = path.with_name(path.name + ".partial")
    partial.write_text(json.dumps(value, indent=2, sort_keys=True) + "\n", encoding="utf-8")
    partial.rename(path)


@app.main()
def main(grid: Grid, context: Context) -> None:
    cfg = context.run_config
    if not cfg["initial-arrays"] or not cfg["out-dir"]:
        raise ValueError("set initial-arrays and out-dir in the run config (--run-config)")
    out = Path(str(cfg["out-dir"]))
    initial = falltool.read_arrays(Path(str(cfg["initial-arrays"])))
    strategy = make_strategy(cfg)
    staging = staging_folder(out, bool(cfg["force"]), context.run_id)
    started = datetime.now(timezone.utc)
    round_seconds: dict[int, float] = {}
    clock = [time.monotonic()]

    offset = int(cfg["round-offset"])
    last = offset + int(cfg["num-server-rounds"])

    def save_round(server_round: int, arrays: ArrayRecord) -> None:
        server_round += offset
        save_arrays(arrays, staging / "rounds" / f"{server_round:03}")
        now = time.monotonic()
        round_seconds[server_round] = now - clock[0]
        clock[0] = now
        log(INFO, "saved the global weights of round %s", server_round)

    try:
        result = strategy.start(
            grid=grid,
            initial_arrays=initial,
            num_rounds=int(cfg["num-server-rounds"]),
            timeout=float(cfg["round-timeout"]),
            train_config=ConfigRecord(),
            evaluate_config=ConfigRecord(),
            evaluate_fn=lambda server_round, arrays: save_round(server_round, arrays),
        )
        shutil.copytree(staging / "rounds" / f"{last:03}", staging / "global")
        history = []
        for r in range(1, int(cfg["num-server-rounds"]) + 1):
            entry = strategy.history.get(r, {})
            entry["round"] = r + offset
            entry["train_metrics"] = dict(result.train_metrics_clientapp.get(r, {}))
            entry["evaluate_metrics"] = dict(result.evaluate_metrics_clientapp.get(r, {}))
            entry["seconds"] = round_seconds.get(r + offset)
            history.append(entry)
        write_json(staging / "history.json", history)
        write_json(staging / RUN_FILE, {
            "format": FORMAT,
            "flwr_version": flwr.__version__,
            "run_id": context.run_id,
            "strategy": type(strategy).__mro__[2].__name__,
            "run_config": dict(cfg),
            "nodes_connected": sorted(grid.get_node_ids()),
            "started": started.isoformat(),
            "finished": datetime.now(timezone.utc).isoformat(),
        })
    except BaseException:
        keep_completed_rounds(staging, out, context.run_id)
        raise
    # The old run leaves only once the new one is in place.
    old = out.parent / f".{out.name}.falltool-flower-old-{context.run_id}"
    if out.exists():
        out.rename(old)
    staging.rename(out)
    shutil.rmtree(old, ignore_errors=True)
    log(INFO, "wrote %s", out)
