#!/usr/bin/env python3
"""Writes the tiny ONNX detectors the eval-vision tests run (cli-tests/fixtures/eval-vision/).

Each graph takes `images` [1, 3, 64, 64] and returns a constant output of a known head layout
(plus 0 x the input mean, so the input is used): the expected boxes are written below.
Requires `pip install onnx` (made with onnx 1.23.2, opset 13). Usage:
    python3 scripts/make-vision-test-models.py
"""
import os

import numpy as np
import onnx
from onnx import TensorProto, helper, numpy_helper

OUT = os.path.join(os.path.dirname(__file__), "..", "cli-tests", "fixtures", "eval-vision")
NAMES = "{0: 'fallen', 1: 'not_fallen'}"


def model(name, out, meta):
    out = np.asarray(out, dtype=np.float32)
    const = numpy_helper.from_array(out, "C")
    zero = numpy_helper.from_array(np.zeros((), dtype=np.float32), "Z")
    nodes = [
        helper.make_node("ReduceMean", ["images"], ["m"], keepdims=0),
        helper.make_node("Mul", ["m", "Z"], ["z"]),
        helper.make_node("Add", ["C", "z"], ["output0"]),
    ]
    g = helper.make_graph(
        nodes,
        name,
        [helper.make_tensor_value_info("images", TensorProto.FLOAT, [1, 3, 64, 64])],
        [helper.make_tensor_value_info("output0", TensorProto.FLOAT, list(out.shape))],
        initializer=[const, zero],
    )
    m = helper.make_model(g, opset_imports=[helper.make_opsetid("", 13)], producer_name="falltool-tests")
    m.ir_version = 8
    for k, v in meta.items():
        p = m.metadata_props.add()
        p.key, p.value = k, v
    onnx.checker.check_model(m)
    onnx.save(m, os.path.join(OUT, name + ".onnx"))


ultra = {"names": NAMES, "imgsz": "[64, 64]", "stride": "32", "task": "detect"}

# v8 [1, 6, 8]: anchor 0 fallen box (12,16)-(28,32) 0.9; anchor 1 overlaps it (0.8, removed by
# NMS); anchor 2 not_fallen (34,26)-(54,38) 0.6; anchor 3 below --ap-conf; the rest zero.
v8 = np.zeros((1, 6, 8))
v8[0, :, 0] = [20, 24, 16, 16, 0.9, 0.05]
v8[0, :, 1] = [21, 24, 16, 16, 0.8, 0.1]
v8[0, :, 2] = [44, 32, 20, 12, 0.1, 0.6]
v8[0, :, 3] = [40, 40, 8, 8, 0.0005, 0.0002]
model("v8", v8, ultra)

# v10 [1, 300, 6]: the same two boxes as x1 y1 x2 y2 score class.
v10 = np.zeros((1, 300, 6))
v10[0, 0] = [12, 16, 28, 32, 0.9, 0]
v10[0, 1] = [34, 26, 54, 38, 0.6, 1]
model("v10", v10, dict(ultra, end2end="True"))

# v5 [1, 8, 7]: objectness x class score gives 0.9 and 0.6 again.
v5 = np.zeros((1, 8, 7))
v5[0, 0] = [20, 24, 16, 16, 0.9, 1.0, 0.05]
v5[0, 1] = [44, 32, 20, 12, 0.8, 0.1, 0.75]
model("v5", v5, ultra)

# FastestDet [1, 7, 2, 2] (no metadata): cell (row 1, col 1) obj 0.9, class 0 score 1.0,
# offsets 0, size logits 0 -> relative box (0.25, 0.25)-(0.75, 0.75), score 0.9^0.6.
fd = np.zeros((1, 7, 2, 2))
fd[0, 0, 1, 1] = 0.9
fd[0, 5, 1, 1] = 1.0
model("fastestdet", fd, {})

# An output no head fits.
model("badshape", np.zeros((1, 10)), {})
