#!/usr/bin/env python3
"""Python reference for bench/vision: Ultralytics-style pre/post-processing around ONNX Runtime.

Per image: letterbox (cv2.resize INTER_LINEAR when the size changes, cv2.copyMakeBorder with
114, centred, Python rounding as Ultralytics), BGR->RGB, HWC->CHW, /255; session.run; then
v8 decoding (max class score > conf), class-wise NMS (torchvision-style greedy, IoU > iou
suppresses, via class offsets), max_det, scale_boxes back and clip. Prints JSON with the mean
seconds per stage over images x runs and the detections of the first run.

Usage: reference_onnxruntime.py MODEL.onnx RUNS THREADS IMAGE...
"""
import json
import sys
import time

import cv2
import numpy as np
import onnxruntime as ort


def letterbox(img, new_shape):
    shape = img.shape[:2]
    r = min(new_shape[0] / shape[0], new_shape[1] / shape[1])
    new_unpad = int(round(shape[1] * r)), int(round(shape[0] * r))
    dw, dh = (new_shape[1] - new_unpad[0]) / 2, (new_shape[0] - new_unpad[1]) / 2
    if shape[::-1] != new_unpad:
        img = cv2.resize(img, new_unpad, interpolation=cv2.INTER_LINEAR)
    top, bottom = int(round(dh - 0.1)), int(round(dh + 0.1))
    left, right = int(round(dw - 0.1)), int(round(dw + 0.1))
    return cv2.copyMakeBorder(img, top, bottom, left, right, cv2.BORDER_CONSTANT, value=(114, 114, 114))


def preprocess(img, shape):
    x = letterbox(img, shape)[..., ::-1].transpose(2, 0, 1)
    return np.ascontiguousarray(x, dtype=np.float32)[None] / 255.0


def nms(boxes, scores, iou):
    order = scores.argsort()[::-1]
    keep = []
    area = (boxes[:, 2] - boxes[:, 0]) * (boxes[:, 3] - boxes[:, 1])
    while order.size:
        i = order[0]
        keep.append(i)
        xx1 = np.maximum(boxes[i, 0], boxes[order[1:], 0])
        yy1 = np.maximum(boxes[i, 1], boxes[order[1:], 1])
        xx2 = np.minimum(boxes[i, 2], boxes[order[1:], 2])
        yy2 = np.minimum(boxes[i, 3], boxes[order[1:], 3])
        inter = np.clip(xx2 - xx1, 0, None) * np.clip(yy2 - yy1, 0, None)
        ovr = inter / (area[i] + area[order[1:]] - inter)
        order = order[1:][ovr <= iou]
    return np.array(keep, dtype=int)


def postprocess(out, img_shape, in_shape, conf=0.25, iou=0.7, max_det=300):
    p = out[0].T  # N x (4 + nc)
    scores = p[:, 4:]
    cls = scores.argmax(1)
    best = scores[np.arange(len(p)), cls]
    m = best > conf
    p, cls, best = p[m], cls[m], best[m]
    xy = np.stack([p[:, 0] - p[:, 2] / 2, p[:, 1] - p[:, 3] / 2, p[:, 0] + p[:, 2] / 2, p[:, 1] + p[:, 3] / 2], 1)
    keep = nms(xy + cls[:, None] * 7680.0, best, iou)[:max_det]
    xy, best, cls = xy[keep], best[keep], cls[keep]
    h0, w0 = img_shape[:2]
    gain = min(in_shape[0] / h0, in_shape[1] / w0)
    pad = round((in_shape[1] - w0 * gain) / 2 - 0.1), round((in_shape[0] - h0 * gain) / 2 - 0.1)
    xy[:, [0, 2]] = ((xy[:, [0, 2]] - pad[0]) / gain).clip(0, w0)
    xy[:, [1, 3]] = ((xy[:, [1, 3]] - pad[1]) / gain).clip(0, h0)
    return xy, best, cls


def main():
    model, runs, threads, images = sys.argv[1], int(sys.argv[2]), int(sys.argv[3]), sys.argv[4:]
    so = ort.SessionOptions()
    if threads:
        so.intra_op_num_threads = threads
    t0 = time.perf_counter()
    sess = ort.InferenceSession(model, so, providers=["CPUExecutionProvider"])
    load = time.perf_counter() - t0
    name = sess.get_inputs()[0].name
    in_shape = sess.get_inputs()[0].shape[2:]
    t = {"preprocess_s": 0.0, "inference_s": 0.0, "postprocess_s": 0.0}
    dets = []
    for path in images:
        img = cv2.imread(path)
        for run in range(runs):
            a = time.perf_counter()
            x = preprocess(img, in_shape)
            b = time.perf_counter()
            out = sess.run(None, {name: x})[0]
            c = time.perf_counter()
            xy, s, k = postprocess(out, img.shape, in_shape)
            d = time.perf_counter()
            t["preprocess_s"] += b - a
            t["inference_s"] += c - b
            t["postprocess_s"] += d - c
            if run == 0:
                dets += [{"image": path.split("/")[-1], "class": int(kk), "score": float(ss), "xyxy": [float(v) for v in bb]} for bb, ss, kk in zip(xy, s, k)]
    n = len(images) * runs
    t = {k: v / n for k, v in t.items()}
    t["total_per_image_s"] = sum(t.values())
    t["load_s"] = load
    print(json.dumps({"onnxruntime": ort.__version__, "timing": t, "detections": dets}))


if __name__ == "__main__":
    main()
