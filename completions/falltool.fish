# Print an optspec for argparse to handle cmd's options that are independent of any subcommand.
function __fish_falltool_global_optspecs
    string join \n json q/quiet h/help V/version
end

function __fish_falltool_needs_command
    # Figure out if the current invocation already has a command.
    set -l cmd (commandline -opc)
    set -e cmd[1]
    argparse -s (__fish_falltool_global_optspecs) -- $cmd 2>/dev/null
    or return
    if set -q argv[1]
        # Also print the command, so this can be used to figure out what it is.
        echo $argv[1]
        return 1
    end
    return 0
end

function __fish_falltool_using_subcommand
    set -l cmd (__fish_falltool_needs_command)
    test -z "$cmd"
    and return 1
    contains -- $cmd[1] $argv
end

complete -c falltool -n "__fish_falltool_needs_command" -l json -d 'Print a machine-readable JSON summary on stdout instead of a table'
complete -c falltool -n "__fish_falltool_needs_command" -s q -l quiet -d 'No progress bars or informational messages on stderr (warnings and errors remain)'
complete -c falltool -n "__fish_falltool_needs_command" -s h -l help -d 'Print help (see more with \'--help\')'
complete -c falltool -n "__fish_falltool_needs_command" -s V -l version -d 'Print version'
complete -c falltool -n "__fish_falltool_needs_command" -f -a "combine-reliability" -d 'Combine per-stage rates or counts into the serial system\'s recall and false alarms'
complete -c falltool -n "__fish_falltool_needs_command" -f -a "eval-vision" -d 'Evaluate YOLO detectors exported to ONNX (paper §"End-to-End YOLO")'
complete -c falltool -n "__fish_falltool_needs_command" -f -a "yolo-convert" -d 'Restructure the E-FPDS fallen-person dataset into the Ultralytics YOLO layout'
complete -c falltool -n "__fish_falltool_needs_command" -f -a "heatmap" -d 'Draw an RSSI heatmap per anchor over an occupancy map'
complete -c falltool -n "__fish_falltool_needs_command" -f -a "help" -d 'Print this message or the help of the given subcommand(s)'
complete -c falltool -n "__fish_falltool_using_subcommand combine-reliability" -l input -d 'Read the stages (and optionally the load) from a TOML or JSON file (by extension)' -r -F
complete -c falltool -n "__fish_falltool_using_subcommand combine-reliability" -l stage -d 'A stage, in series order: ROLE:key=value,... with ROLE detector, navigation or confirmer and the keys of the input file (e.g. detector:sensitivity=0.99,specificity=0.98 or navigation:successes=19,trials=20). Repeat for each stage' -r
complete -c falltool -n "__fish_falltool_using_subcommand combine-reliability" -l triggers-per-day -d 'Non-fall detector triggers per day (overrides the file\'s load)' -r
complete -c falltool -n "__fish_falltool_using_subcommand combine-reliability" -l windows-per-day -d 'Windows the detector classifies per day (overrides the file\'s load)' -r
complete -c falltool -n "__fish_falltool_using_subcommand combine-reliability" -l rate-hz -d 'Sampling rate of the IMU stream in Hz; with --step gives 86,400 · rate / step windows a day (20 Hz, step 10: 172,800; 50 Hz, step 10: 432,000)' -r
complete -c falltool -n "__fish_falltool_using_subcommand combine-reliability" -l step -d 'Samples between the starts of consecutive windows (with --rate-hz)' -r
complete -c falltool -n "__fish_falltool_using_subcommand combine-reliability" -l window-fp-rate -d 'Per-window false-positive rate of the detector (default: 1 − its specificity)' -r
complete -c falltool -n "__fish_falltool_using_subcommand combine-reliability" -l policy -d 'Decision policy: strict, escalate, retries=K, or a mix such as escalate+retries=2. Repeat to compare; default: strict, escalate and retries=3' -r
complete -c falltool -n "__fish_falltool_using_subcommand combine-reliability" -l draws -d 'Monte Carlo draws for the intervals (only used when some stage is given as counts)' -r
complete -c falltool -n "__fish_falltool_using_subcommand combine-reliability" -l seed -d 'Seed for the Monte Carlo draws' -r
complete -c falltool -n "__fish_falltool_using_subcommand combine-reliability" -l min-recall -d 'Check: fail (exit 1) if any requested policy\'s recall is below this' -r
complete -c falltool -n "__fish_falltool_using_subcommand combine-reliability" -l max-false-alarms-per-day -d 'Check: fail (exit 1) if any requested policy gives more false alarms per day than this' -r
complete -c falltool -n "__fish_falltool_using_subcommand combine-reliability" -l out -d 'Also write report.json and manifest.json into this folder' -r -F
complete -c falltool -n "__fish_falltool_using_subcommand combine-reliability" -l paper -d 'Use the paper\'s inputs: detector accuracy 0.9919, navigation success 0.95, vision accuracy 0.9633 (failure 0.0367), and a 20 Hz stream classified every 10 samples (172,800 windows a day). Accuracies stand in for specificities, as the paper gives no other figure'
complete -c falltool -n "__fish_falltool_using_subcommand combine-reliability" -l force -d 'Replace an existing --out folder'
complete -c falltool -n "__fish_falltool_using_subcommand combine-reliability" -l json -d 'Print a machine-readable JSON summary on stdout instead of a table'
complete -c falltool -n "__fish_falltool_using_subcommand combine-reliability" -s q -l quiet -d 'No progress bars or informational messages on stderr (warnings and errors remain)'
complete -c falltool -n "__fish_falltool_using_subcommand combine-reliability" -s h -l help -d 'Print help (see more with \'--help\')'
complete -c falltool -n "__fish_falltool_using_subcommand combine-reliability" -s V -l version -d 'Print version'
complete -c falltool -n "__fish_falltool_using_subcommand eval-vision" -l model -d 'An ONNX detector; repeat to compare models' -r -F
complete -c falltool -n "__fish_falltool_using_subcommand eval-vision" -l data -d 'The dataset\'s data.yaml' -r -F
complete -c falltool -n "__fish_falltool_using_subcommand eval-vision" -l split -d 'Which split to evaluate' -r
complete -c falltool -n "__fish_falltool_using_subcommand eval-vision" -l out -d 'Output folder' -r -F
complete -c falltool -n "__fish_falltool_using_subcommand eval-vision" -l backend -d 'Inference engine: auto (ONNX Runtime if found via ORT_DYLIB_PATH or an installed onnxruntime Python package, else tract), ort or tract' -r -f -a "auto\t'ONNX Runtime when its library can be found, tract otherwise'
ort\t'ONNX Runtime (error if its library cannot be found or loaded)'
tract\t'tract (pure Rust)'"
complete -c falltool -n "__fish_falltool_using_subcommand eval-vision" -l head -d 'Output layout (default: detected from the output shape and metadata)' -r -f -a "v8\t'Ultralytics YOLOv8 / YOLO11 / YOLO12, `[1, 4+nc, N]`'
v10\t'YOLOv10 end-to-end, `[1, 300, 6]`'
v5\t'YOLOv5, `[1, N, 5+nc]`'
fastestdet\t'FastestDet, `[1, 5+nc, H, W]`'"
complete -c falltool -n "__fish_falltool_using_subcommand eval-vision" -l conf -d 'Confidence for precision, recall and the confusion matrix' -r
complete -c falltool -n "__fish_falltool_using_subcommand eval-vision" -l ap-conf -d 'Confidence floor of the detections that AP is computed from (Ultralytics\' val: 0.001)' -r
complete -c falltool -n "__fish_falltool_using_subcommand eval-vision" -l iou -d 'IoU threshold of the class-wise NMS' -r
complete -c falltool -n "__fish_falltool_using_subcommand eval-vision" -l max-det -d 'Maximum detections per image' -r
complete -c falltool -n "__fish_falltool_using_subcommand eval-vision" -l class-map -d 'Map model classes to dataset classes by name: \'Fall=fallen,Normal=not_fallen\'. Without it classes match by name (case-insensitive; \'_\', \'-\' and \' \' alike)' -r
complete -c falltool -n "__fish_falltool_using_subcommand eval-vision" -l names -d 'Class names, one per line, for models without Ultralytics `names` metadata' -r -F
complete -c falltool -n "__fish_falltool_using_subcommand eval-vision" -l imgsz -d 'Input size for models with symbolic input dimensions' -r
complete -c falltool -n "__fish_falltool_using_subcommand eval-vision" -l runs -d 'Passes over the split for timing (detections come from the first)' -r
complete -c falltool -n "__fish_falltool_using_subcommand eval-vision" -l threads -d 'ONNX Runtime intra-op threads (0: its default)' -r
complete -c falltool -n "__fish_falltool_using_subcommand eval-vision" -l limit -d 'Evaluate only the first N images of the split (sorted by path); with --multi-stage also of the train split' -r
complete -c falltool -n "__fish_falltool_using_subcommand eval-vision" -l train-split -d 'The train split for --multi-stage' -r
complete -c falltool -n "__fish_falltool_using_subcommand eval-vision" -l seed -d 'Seed of the multi-stage classifiers' -r
complete -c falltool -n "__fish_falltool_using_subcommand eval-vision" -l multi-stage -d 'Multi-stage mode (paper §"Multi Stage Detection"): each --model is a COCO detector; its boxes at --conf on the train split and on --split become extract_features vectors and random forest, logistic regression, gradient boosting and SVM classifiers are trained on train and reported on --split (image label: fallen if any person is fallen). No end-to-end detection metrics are computed in this mode'
complete -c falltool -n "__fish_falltool_using_subcommand eval-vision" -l force -d 'Replace an existing --out folder'
complete -c falltool -n "__fish_falltool_using_subcommand eval-vision" -l json -d 'Print a machine-readable JSON summary on stdout instead of a table'
complete -c falltool -n "__fish_falltool_using_subcommand eval-vision" -s q -l quiet -d 'No progress bars or informational messages on stderr (warnings and errors remain)'
complete -c falltool -n "__fish_falltool_using_subcommand eval-vision" -s h -l help -d 'Print help (see more with \'--help\')'
complete -c falltool -n "__fish_falltool_using_subcommand eval-vision" -s V -l version -d 'Print version'
complete -c falltool -n "__fish_falltool_using_subcommand yolo-convert" -l input -d 'The E-FPDS root (the folder holding split1 … split13)' -r -F
complete -c falltool -n "__fish_falltool_using_subcommand yolo-convert" -l out -d 'The YOLO dataset folder to create' -r -F
complete -c falltool -n "__fish_falltool_using_subcommand yolo-convert" -l imgsz -d 'Resize every image to this size: N (N×N) or WxH. Default: keep the original size' -r
complete -c falltool -n "__fish_falltool_using_subcommand yolo-convert" -l resize -d 'How --imgsz resizes: letterbox (keep aspect ratio, pad with grey 114 to exactly the size, as Ultralytics), fit (keep aspect ratio, no padding) or stretch' -r -f -a "letterbox\t'Keep the aspect ratio and pad to exactly the target size (Ultralytics\' letterbox)'
fit\t'Keep the aspect ratio, scale the longer side to the target, no padding'
stretch\t'Scale each axis independently to the target size'"
complete -c falltool -n "__fish_falltool_using_subcommand yolo-convert" -l train -d 'E-FPDS folders for the train split (numbers and ranges, e.g. 1-3,10,11)' -r
complete -c falltool -n "__fish_falltool_using_subcommand yolo-convert" -l val -d 'E-FPDS folders for the val split' -r
complete -c falltool -n "__fish_falltool_using_subcommand yolo-convert" -l test -d 'E-FPDS folders for the test split' -r
complete -c falltool -n "__fish_falltool_using_subcommand yolo-convert" -l strict -d 'Treat any dropped annotation row as an error (exit 2) instead of a warning'
complete -c falltool -n "__fish_falltool_using_subcommand yolo-convert" -l force -d 'Replace an existing --out folder'
complete -c falltool -n "__fish_falltool_using_subcommand yolo-convert" -l json -d 'Print a machine-readable JSON summary on stdout instead of a table'
complete -c falltool -n "__fish_falltool_using_subcommand yolo-convert" -s q -l quiet -d 'No progress bars or informational messages on stderr (warnings and errors remain)'
complete -c falltool -n "__fish_falltool_using_subcommand yolo-convert" -s h -l help -d 'Print help (see more with \'--help\')'
complete -c falltool -n "__fish_falltool_using_subcommand yolo-convert" -s V -l version -d 'Print version'
complete -c falltool -n "__fish_falltool_using_subcommand heatmap" -l fingerprint -d 'Fingerprint CSV (bag-to-fingerprint\'s output, or any table with --x-col/--y-col/--rssi-cols)' -r -F
complete -c falltool -n "__fish_falltool_using_subcommand heatmap" -l map -d 'nav2 map YAML (image, resolution, origin, negate, thresholds, mode)' -r -F
complete -c falltool -n "__fish_falltool_using_subcommand heatmap" -l out -d 'Output folder for the PNGs, blocks.csv, summary.json and manifest.json' -r -F
complete -c falltool -n "__fish_falltool_using_subcommand heatmap" -l block -d 'Block side in map pixels over which RSSI is averaged' -r
complete -c falltool -n "__fish_falltool_using_subcommand heatmap" -l x-col -d 'Column holding x (metres, map frame)' -r
complete -c falltool -n "__fish_falltool_using_subcommand heatmap" -l y-col -d 'Column holding y (metres, map frame)' -r
complete -c falltool -n "__fish_falltool_using_subcommand heatmap" -l rssi-cols -d 'Anchor columns, comma-separated; a trailing * matches a prefix (rssi_*). Default: every column but Timestamp, X_Pos and Y_Pos of a bag-to-fingerprint table' -r
complete -c falltool -n "__fish_falltool_using_subcommand heatmap" -l missing-value -d 'Treat this RSSI value as "no reading" (e.g. -100 for a table written with --fill -100)' -r
complete -c falltool -n "__fish_falltool_using_subcommand heatmap" -l range -d 'Colour range LOW:HIGH in dBm (default: the block means of all anchors, to whole dB)' -r
complete -c falltool -n "__fish_falltool_using_subcommand heatmap" -l anchor-positions -d 'Anchor positions to mark (CSV with columns id, x, y)' -r -F
complete -c falltool -n "__fish_falltool_using_subcommand heatmap" -l size -d 'Longest side of the map panel in screen pixels' -r
complete -c falltool -n "__fish_falltool_using_subcommand heatmap" -l full-map -d 'Show the whole map (default: the measurement points plus a metre, or the known cells when no point lies on the map)'
complete -c falltool -n "__fish_falltool_using_subcommand heatmap" -l force -d 'Replace an existing --out folder'
complete -c falltool -n "__fish_falltool_using_subcommand heatmap" -l json -d 'Print a machine-readable JSON summary on stdout instead of a table'
complete -c falltool -n "__fish_falltool_using_subcommand heatmap" -s q -l quiet -d 'No progress bars or informational messages on stderr (warnings and errors remain)'
complete -c falltool -n "__fish_falltool_using_subcommand heatmap" -s h -l help -d 'Print help (see more with \'--help\')'
complete -c falltool -n "__fish_falltool_using_subcommand heatmap" -s V -l version -d 'Print version'
complete -c falltool -n "__fish_falltool_using_subcommand help; and not __fish_seen_subcommand_from combine-reliability eval-vision yolo-convert heatmap help" -f -a "combine-reliability" -d 'Combine per-stage rates or counts into the serial system\'s recall and false alarms'
complete -c falltool -n "__fish_falltool_using_subcommand help; and not __fish_seen_subcommand_from combine-reliability eval-vision yolo-convert heatmap help" -f -a "eval-vision" -d 'Evaluate YOLO detectors exported to ONNX (paper §"End-to-End YOLO")'
complete -c falltool -n "__fish_falltool_using_subcommand help; and not __fish_seen_subcommand_from combine-reliability eval-vision yolo-convert heatmap help" -f -a "yolo-convert" -d 'Restructure the E-FPDS fallen-person dataset into the Ultralytics YOLO layout'
complete -c falltool -n "__fish_falltool_using_subcommand help; and not __fish_seen_subcommand_from combine-reliability eval-vision yolo-convert heatmap help" -f -a "heatmap" -d 'Draw an RSSI heatmap per anchor over an occupancy map'
complete -c falltool -n "__fish_falltool_using_subcommand help; and not __fish_seen_subcommand_from combine-reliability eval-vision yolo-convert heatmap help" -f -a "help" -d 'Print this message or the help of the given subcommand(s)'
