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
complete -c falltool -n "__fish_falltool_needs_command" -f -a "heatmap" -d 'Draw an RSSI heatmap per anchor over an occupancy map'
complete -c falltool -n "__fish_falltool_needs_command" -f -a "sisfall-prep" -d 'Turn the raw SisFall dataset into labelled, split, normalised windows for fl-sim'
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
complete -c falltool -n "__fish_falltool_using_subcommand sisfall-prep" -l input -d 'The SisFall root folder (holding SA01 … SE15)' -r -F
complete -c falltool -n "__fish_falltool_using_subcommand sisfall-prep" -l out -d 'Output folder (windows.parquet, scaler.json, trials.csv, manifest.json)' -r -F
complete -c falltool -n "__fish_falltool_using_subcommand sisfall-prep" -l preset -d 'paper: the authors\' published settings — ADXL345 + gyro, 20 Hz by linear interpolation on a 50 ms grid (40 rows × 50 ms = the paper\'s 2 s windows; the paper\'s text says 50 Hz, their code does 20 Hz), EWM span 5 adjust=false, no Savitzky–Golay, window 40 step 10, momentum fall windows, subject split. Cannot be combined with the processing flags' -r -f -a "paper\t'The authors\' published settings (see --preset)'"
complete -c falltool -n "__fish_falltool_using_subcommand sisfall-prep" -l accel -d 'Accelerometer for the 3 acceleration channels (always with the ITG3200 gyroscope)' -r -f -a "adxl345\t'ADXL345 (columns 1–3), 13 bit over ±16 g: what the authors used'
mma8451q\t'MMA8451Q (columns 7–9), 14 bit over ±8 g'"
complete -c falltool -n "__fish_falltool_using_subcommand sisfall-prep" -l rate -d 'Output rate in Hz (SisFall is 200 Hz)' -r
complete -c falltool -n "__fish_falltool_using_subcommand sisfall-prep" -l resample -d 'Resampling method: linear (interpolate on the k/rate grid, the authors\' code; for integer ratios that is every k-th sample, which aliases) or poly (anti-aliased, exactly scipy.signal.resample_poly: Kaiser β = 5 FIR, half-length 10·max(up, down))' -r -f -a "linear\t'Linear interpolation on the new time grid (the authors\' code); for integer ratios this is taking every k-th sample, which aliases'
poly\t'Polyphase FIR resampling, as scipy.signal.resample_poly (anti-aliased)'"
complete -c falltool -n "__fish_falltool_using_subcommand sisfall-prep" -l smooth -d 'Smoothing steps, applied in the order given (comma-separated): ewm, savgol, or none' -r -f -a "ewm\t'pandas ewm(...).mean() with --ewm-span or --ewm-alpha and --ewm-adjust'
savgol\t'scipy savgol_filter with --savgol-window and --savgol-order, mode \'interp\''
none\t'No smoothing'"
complete -c falltool -n "__fish_falltool_using_subcommand sisfall-prep" -l ewm-span -d 'EWM span s (α = 2/(s + 1)), pandas semantics' -r
complete -c falltool -n "__fish_falltool_using_subcommand sisfall-prep" -l ewm-alpha -d 'EWM smoothing factor α in (0, 1] (instead of --ewm-span)' -r
complete -c falltool -n "__fish_falltool_using_subcommand sisfall-prep" -l ewm-adjust -d 'pandas\' adjust: true divides by the decaying weight sum, false is the recursive y_t = (1 − α)·y_(t−1) + α·x_t' -r -f -a "true\t''
false\t''"
complete -c falltool -n "__fish_falltool_using_subcommand sisfall-prep" -l savgol-window -d 'Savitzky–Golay window length (odd), as scipy.signal.savgol_filter' -r
complete -c falltool -n "__fish_falltool_using_subcommand sisfall-prep" -l savgol-order -d 'Savitzky–Golay polynomial order (< window)' -r
complete -c falltool -n "__fish_falltool_using_subcommand sisfall-prep" -l window -d 'Window length in rows of the resampled series' -r
complete -c falltool -n "__fish_falltool_using_subcommand sisfall-prep" -l step -d 'Rows between consecutive window starts' -r
complete -c falltool -n "__fish_falltool_using_subcommand sisfall-prep" -l fall-windows -d 'Which windows of fall trials to keep: all, or momentum (the authors\' rule: a window is kept when its gyroscope momentum — Σ_t |value| averaged over gyro x y z — and its accelerometer momentum both exceed min + threshold·(max − min) over the trial\'s windows; if none passes both, those passing the gyroscope test are kept)' -r -f -a "all\t'Keep every window of fall trials'
momentum\t'The authors\' rule: keep the windows around the impact (see --momentum-threshold)'"
complete -c falltool -n "__fish_falltool_using_subcommand sisfall-prep" -l momentum-threshold -d 'Threshold of the momentum rule, as a fraction of the trial\'s momentum range' -r
complete -c falltool -n "__fish_falltool_using_subcommand sisfall-prep" -l split -d 'How to split: subjects (the paper\'s subject-independent protocol) or windows (random window-level split; leaky, for measuring the leak)' -r -f -a "subjects\t'Subject-independent: each subject\'s windows all land in one of L, D_train, D_test'
windows\t'Each window assigned at random (LEAKY: overlapping windows of one trial land on both sides; the manifest measures the leak)'"
complete -c falltool -n "__fish_falltool_using_subcommand sisfall-prep" -l labeled-fraction -d 'Fraction of subjects (or windows) forming the cloud\'s labelled set L' -r
complete -c falltool -n "__fish_falltool_using_subcommand sisfall-prep" -l test-fraction -d 'Fraction of D (subjects or windows outside L) forming D_test; the rest is D_train' -r
complete -c falltool -n "__fish_falltool_using_subcommand sisfall-prep" -l seed -d 'Seed of the split (ChaCha8)' -r
complete -c falltool -n "__fish_falltool_using_subcommand sisfall-prep" -l force -d 'Replace an existing --out folder'
complete -c falltool -n "__fish_falltool_using_subcommand sisfall-prep" -l no-scale -d 'Write unscaled windows (physical units) to windows.parquet; scaler.json is still written, marked as not applied'
complete -c falltool -n "__fish_falltool_using_subcommand sisfall-prep" -l skip-bad -d 'Skip malformed files (bad line, unknown activity or subject, empty file) instead of stopping; they are counted and listed in the manifest'
complete -c falltool -n "__fish_falltool_using_subcommand sisfall-prep" -l json -d 'Print a machine-readable JSON summary on stdout instead of a table'
complete -c falltool -n "__fish_falltool_using_subcommand sisfall-prep" -s q -l quiet -d 'No progress bars or informational messages on stderr (warnings and errors remain)'
complete -c falltool -n "__fish_falltool_using_subcommand sisfall-prep" -s h -l help -d 'Print help (see more with \'--help\')'
complete -c falltool -n "__fish_falltool_using_subcommand sisfall-prep" -s V -l version -d 'Print version'
complete -c falltool -n "__fish_falltool_using_subcommand help; and not __fish_seen_subcommand_from combine-reliability heatmap sisfall-prep help" -f -a "combine-reliability" -d 'Combine per-stage rates or counts into the serial system\'s recall and false alarms'
complete -c falltool -n "__fish_falltool_using_subcommand help; and not __fish_seen_subcommand_from combine-reliability heatmap sisfall-prep help" -f -a "heatmap" -d 'Draw an RSSI heatmap per anchor over an occupancy map'
complete -c falltool -n "__fish_falltool_using_subcommand help; and not __fish_seen_subcommand_from combine-reliability heatmap sisfall-prep help" -f -a "sisfall-prep" -d 'Turn the raw SisFall dataset into labelled, split, normalised windows for fl-sim'
complete -c falltool -n "__fish_falltool_using_subcommand help; and not __fish_seen_subcommand_from combine-reliability heatmap sisfall-prep help" -f -a "help" -d 'Print this message or the help of the given subcommand(s)'
