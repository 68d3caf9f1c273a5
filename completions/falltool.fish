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
complete -c falltool -n "__fish_falltool_needs_command" -f -a "sisfall-prep" -d 'Turn the raw SisFall dataset into labelled, split, normalised windows for fl-sim'
complete -c falltool -n "__fish_falltool_needs_command" -f -a "fl-sim" -d 'Train the paper\'s semi-supervised fall detector (LSTM autoencoder, federated or central, then a classifier on the frozen encoder) and evaluate it on the users\' data D'
complete -c falltool -n "__fish_falltool_needs_command" -f -a "fl-train-local" -d 'Train one FL client for one round, exactly as fl-sim trains it: --local-epochs epochs on --subject\'s D_train ADL windows from the --global weights, a fresh Adam, and the random stream fl-sim gives that client in that round (seeded by --seed, --round and the client\'s index among fl-sim\'s clients). FedAvg of such updates, weighted by num_examples, is fl-sim\'s round. --init writes the global weights fl-sim starts from instead; --evaluate only measures the --global weights\' reconstruction error on the client\'s windows'
complete -c falltool -n "__fish_falltool_needs_command" -f -a "fl-client" -d 'Join a Flower SuperLink as a SuperNode and train the paper\'s autoencoder on one subject\'s windows: register and activate the node\'s key, heartbeat, answer each train message with a local step (fl-train-local\'s) and each evaluate message with the reconstruction MSE'
complete -c falltool -n "__fish_falltool_needs_command" -f -a "bag-to-fingerprint" -d 'Build the paper\'s RSSI fingerprint table from a ROS 2 bag'
complete -c falltool -n "__fish_falltool_needs_command" -f -a "heatmap" -d 'Draw an RSSI heatmap per anchor over an occupancy map'
complete -c falltool -n "__fish_falltool_needs_command" -f -a "train-localizer" -d 'Train and compare BLE RSSI localizers (the paper\'s Table of six models, with and without new features) and save the best for pipeline-run; `predict` applies a saved model'
complete -c falltool -n "__fish_falltool_needs_command" -f -a "yolo-convert" -d 'Restructure the E-FPDS fallen-person dataset into the Ultralytics YOLO layout'
complete -c falltool -n "__fish_falltool_needs_command" -f -a "eval-vision" -d 'Evaluate YOLO detectors exported to ONNX (paper §"End-to-End YOLO")'
complete -c falltool -n "__fish_falltool_needs_command" -f -a "pipeline-run" -d 'Replay recorded scenarios through the online framework and measure it'
complete -c falltool -n "__fish_falltool_needs_command" -f -a "combine-reliability" -d 'Combine per-stage rates or counts into the serial system\'s recall and false alarms'
complete -c falltool -n "__fish_falltool_needs_command" -f -a "help" -d 'Print this message or the help of the given subcommand(s)'
complete -c falltool -n "__fish_falltool_using_subcommand sisfall-prep" -l input -d 'The SisFall root folder (holding SA01 … SE15)' -r -F
complete -c falltool -n "__fish_falltool_using_subcommand sisfall-prep" -l out -d 'Output folder (windows.parquet, scaler.json, trials.csv, manifest.json)' -r -F
complete -c falltool -n "__fish_falltool_using_subcommand sisfall-prep" -l preset -d 'paper: the authors\' published settings — ADXL345 + gyro, 20 Hz by linear interpolation on a 50 ms grid (40 rows × 50 ms = the paper\'s 2 s windows; the paper\'s text says 50 Hz, their code does 20 Hz), EWM span 5 adjust=false, no Savitzky–Golay, window 40 step 10, momentum fall windows, subject split. authors: the same processing with the authors\' code\'s split (--split authors) and scaler (--scaler-fit d), the protocol their table came from. authors-exact: authors, with the data their code actually produced — millisecond stamps stored as int16, which wrap after 32.767 s (--resample linear-int16: a 100 s trial becomes 65.5 s of interleaved pieces, 128 windows instead of 197), and their Flower App\'s fall rule (--fall-windows momentum-both); a replica of their bug for comparison, never a recommendation. Cannot be combined with the processing flags' -r -f -a "paper\t'The authors\' published settings (see --preset)'
authors\t'The paper\'s settings with the authors\' code\'s split and scaler (see --preset)'
authors-exact\t'The authors\' data as their code produced it, int16 overflow included (see --preset)'"
complete -c falltool -n "__fish_falltool_using_subcommand sisfall-prep" -l accel -d 'Accelerometer for the 3 acceleration channels (always with the ITG3200 gyroscope)' -r -f -a "adxl345\t'ADXL345 (columns 1–3), 13 bit over ±16 g: what the authors used'
mma8451q\t'MMA8451Q (columns 7–9), 14 bit over ±8 g'"
complete -c falltool -n "__fish_falltool_using_subcommand sisfall-prep" -l rate -d 'Output rate in Hz (SisFall is 200 Hz)' -r
complete -c falltool -n "__fish_falltool_using_subcommand sisfall-prep" -l resample -d 'Resampling method: linear (interpolate on the k/rate grid, the authors\' code; for integer ratios that is every k-th sample, which aliases), poly (anti-aliased, exactly scipy.signal.resample_poly: Kaiser β = 5 FIR, half-length 10·max(up, down)) or linear-int16 (linear on the authors\' int16 millisecond stamps, which wrap after 32.767 s, as pandas 2.0.3 ran their code; whole milliseconds per sample only)' -r -f -a "linear\t'Linear interpolation on the new time grid (the authors\' code); for integer ratios this is taking every k-th sample, which aliases'
poly\t'Polyphase FIR resampling, as scipy.signal.resample_poly (anti-aliased)'
linear-int16\t'Linear, on the authors\' int16 millisecond stamps, which wrap after 32.767 s (their code\'s overflow, replayed for `--preset authors-exact`; see [`signal::Int16StampResampler`]). A live stream is resampled as `linear`'"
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
complete -c falltool -n "__fish_falltool_using_subcommand sisfall-prep" -l fall-windows -d 'Which windows of fall trials to keep: all, or momentum (the authors\' rule: a window is kept when its gyroscope momentum — Σ_t |value| averaged over gyro x y z — and its accelerometer momentum both exceed min + threshold·(max − min) over the trial\'s windows; if none passes both, those passing the gyroscope test are kept), or momentum-both (the same without that fall-back, as the authors\' Flower App keeps them)' -r -f -a "all\t'Keep every window of fall trials'
momentum\t'The authors\' rule: keep the windows around the impact (see --momentum-threshold)'
momentum-both\t'The rule as the authors\' Flower App applies it: both tests, without momentum\'s fall-back to the gyroscope test (a fall may keep no window)'"
complete -c falltool -n "__fish_falltool_using_subcommand sisfall-prep" -l momentum-threshold -d 'Threshold of the momentum rule, as a fraction of the trial\'s momentum range' -r
complete -c falltool -n "__fish_falltool_using_subcommand sisfall-prep" -l split -d 'How to split: subjects (the paper\'s subject-independent protocol), windows (random window-level split; leaky, for measuring the leak) or authors (the authors\' code: their 16 labelled users by scikit-learn\'s train_test_split, D_test 15 % of each D user\'s ADL windows)' -r -f -a "subjects\t'Subject-independent: each subject\'s windows all land in one of L, D_train, D_test'
windows\t'Each window assigned at random (LEAKY: overlapping windows of one trial land on both sides; the manifest measures the leak)'
authors\t'The authors\' code (`fl_fall/dataset.py`, `task.py`, `classifier.py`): scikit-learn\'s `train_test_split(users, test_size=0.4, random_state=42)` over the user numbers (SA01–23 → 1–23, SE01–15 → 24–38), the 40 % part as L; D_test is 15 % of each D user\'s ADL windows (`train_test_split(test_size=0.15, random_state=42)`, windows in file order); --labeled-fraction, --test-fraction and --seed are not used'"
complete -c falltool -n "__fish_falltool_using_subcommand sisfall-prep" -l scaler-fit -d 'Which windows the min-max scaler is fitted on: training (L ∪ D_train) or d (the users\' data D, as the authors\' code does)' -r -f -a "training\t'The windows models train on: L ∪ D_train'
d\t'The users\' data D = D_train ∪ D_test (the authors\' code fits on its "train" users, which are D)'"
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
complete -c falltool -n "__fish_falltool_using_subcommand fl-sim" -l data -d 'sisfall-prep output folder (windows.parquet, scaler.json, trials.csv, manifest.json)' -r -F
complete -c falltool -n "__fish_falltool_using_subcommand fl-sim" -l out -d 'Output folder' -r -F
complete -c falltool -n "__fish_falltool_using_subcommand fl-sim" -l mode -d 'fl: federated autoencoder (FedAvg); cl: centralised baseline' -r -f -a "fl\t'One simulated edge client per D_train subject, FedAvg each round'
cl\t'The same autoencoder trained centrally on all of D_train'"
complete -c falltool -n "__fish_falltool_using_subcommand fl-sim" -l preset -d 'authors: the authors\' protocol as their code trains it — no L2 (their GradientTape loops minimise the MSE alone, so the declared l2(0.01) never reaches the gradient), the Flower App\'s autoencoder at HEAD (LSTM 64-32-64, batch 256, Adam 1e-4, on ADL windows; the paper-era commit had LSTM 128, batch 128: --lstm-units 128 --batch-size 128) and the paper-era classifier 256-64; it differs from the defaults in the classifier only. Use it on `sisfall-prep --preset authors` or `authors-exact` output. Flags given explicitly override it' -r -f -a "authors\t'The authors\' protocol, commit by commit (see --preset)'"
complete -c falltool -n "__fish_falltool_using_subcommand fl-sim" -l l2 -d 'L2 coefficient on the LSTM input kernels, added to the loss [default: 0]. The authors\' kernels declare l2(0.01) but their training never applies it; 0.01 was falltool\'s default before, and costs accuracy (BENCHMARKS.md)' -r
complete -c falltool -n "__fish_falltool_using_subcommand fl-sim" -l lstm-units -d 'Units of the outer LSTM layers (encoder and decoder) [default: 64]' -r
complete -c falltool -n "__fish_falltool_using_subcommand fl-sim" -l latent-units -d 'Units of the latent LSTM layer [default: 32]' -r
complete -c falltool -n "__fish_falltool_using_subcommand fl-sim" -l classifier-units -d 'Hidden dense layers of the classifier, comma-separated [default: 512,128; authors: 256,64]' -r
complete -c falltool -n "__fish_falltool_using_subcommand fl-sim" -l autoencoder-windows -d 'Which D_train windows train the autoencoder: adl, or all (falls included) [default: adl]' -r -f -a "adl\t'The ADL windows (the paper; the authors\' Flower App and paper-era CL)'
all\t'Every window, falls included (the authors\' CL at HEAD)'"
complete -c falltool -n "__fish_falltool_using_subcommand fl-sim" -l rounds -d 'FL rounds' -r
complete -c falltool -n "__fish_falltool_using_subcommand fl-sim" -l epochs -d 'CL epochs' -r
complete -c falltool -n "__fish_falltool_using_subcommand fl-sim" -l local-epochs -d 'Local epochs each selected client trains per round' -r
complete -c falltool -n "__fish_falltool_using_subcommand fl-sim" -l client-fraction -d 'Fraction of the clients selected each round (seeded; at least one)' -r
complete -c falltool -n "__fish_falltool_using_subcommand fl-sim" -l dropout-rate -d 'Probability that a selected client fails a round and sends no update (seeded)' -r
complete -c falltool -n "__fish_falltool_using_subcommand fl-sim" -l proximal-mu -d 'FedProx: each client adds μ/2 · ‖w − w_global‖² to its local loss (0: FedAvg, the paper)' -r
complete -c falltool -n "__fish_falltool_using_subcommand fl-sim" -l batch-size -d 'Autoencoder minibatch size [default: 256]' -r
complete -c falltool -n "__fish_falltool_using_subcommand fl-sim" -l learning-rate -d 'Autoencoder Adam learning rate' -r
complete -c falltool -n "__fish_falltool_using_subcommand fl-sim" -l classifier-epochs -d 'Classifier epochs on L' -r
complete -c falltool -n "__fish_falltool_using_subcommand fl-sim" -l classifier-batch-size -d 'Classifier minibatch size' -r
complete -c falltool -n "__fish_falltool_using_subcommand fl-sim" -l classifier-learning-rate -d 'Classifier Adam learning rate' -r
complete -c falltool -n "__fish_falltool_using_subcommand fl-sim" -l seed -d 'Seed for initialisation, shuffling, dropout masks and client selection' -r
complete -c falltool -n "__fish_falltool_using_subcommand fl-sim" -l threads -d 'CPU threads: in fl mode clients of a round train in parallel, one thread each; in cl mode each batch\'s rows are split over the threads. Results do not depend on it; more than the machine\'s CPUs are capped with a warning' -r
complete -c falltool -n "__fish_falltool_using_subcommand fl-sim" -l validation-subjects -d 'Hold this many subjects of L out of the classifier\'s training and validate on them each epoch; the epoch of lowest validation loss is kept (D\'s metrics for the last epoch are reported beside). 0: none (the paper)' -r
complete -c falltool -n "__fish_falltool_using_subcommand fl-sim" -l patience -d 'With --validation-subjects: stop after this many epochs without improvement' -r
complete -c falltool -n "__fish_falltool_using_subcommand fl-sim" -l class-weight -d 'Class weights of the classifier\'s loss: none (the paper) or balanced (n / (2 n_c))' -r -f -a "none\t'Every window weighs 1 (the paper)'
balanced\t'scikit-learn\'s "balanced": class c weighs n / (2 · n_c); the loss is the mean of the weighted per-window losses, as Keras applies `class_weight`'"
complete -c falltool -n "__fish_falltool_using_subcommand fl-sim" -l autoencoder -d 'Take this autoencoder instead of training one; train the classifier on it. PATH is an earlier run\'s model folder (or fl-sim output folder), whose architecture (LSTM sizes, L2) and mode are the folder\'s; or bare weights of the architecture the flags describe: a folder of NAME.npy files (a Flower run\'s global weights) or a safetensors file' -r -F
complete -c falltool -n "__fish_falltool_using_subcommand fl-sim" -l evaluate-model -d 'Train nothing: evaluate an earlier run\'s whole model (autoencoder and classifier) on --data, streaming evaluation included' -r -F
complete -c falltool -n "__fish_falltool_using_subcommand fl-sim" -l k -d 'Positive windows among the last --n that fire a trigger' -r
complete -c falltool -n "__fish_falltool_using_subcommand fl-sim" -l n -d 'Windows the debouncer looks back over' -r
complete -c falltool -n "__fish_falltool_using_subcommand fl-sim" -l threshold -d 'A window is positive when its fall probability is at least this' -r
complete -c falltool -n "__fish_falltool_using_subcommand fl-sim" -l refractory-s -d 'After a trigger, no other trigger for this long' -r
complete -c falltool -n "__fish_falltool_using_subcommand fl-sim" -l standardize-latents -d 'Standardise the latents (per feature, fitted on the classifier\'s training latents) before the classifier; saved in model/config.json and applied by pipeline-run'
complete -c falltool -n "__fish_falltool_using_subcommand fl-sim" -l quick -d 'Smoke configuration: 2 rounds / epochs and 2 classifier epochs'
complete -c falltool -n "__fish_falltool_using_subcommand fl-sim" -l force -d 'Replace an existing --out folder'
complete -c falltool -n "__fish_falltool_using_subcommand fl-sim" -l json -d 'Print a machine-readable JSON summary on stdout instead of a table'
complete -c falltool -n "__fish_falltool_using_subcommand fl-sim" -s q -l quiet -d 'No progress bars or informational messages on stderr (warnings and errors remain)'
complete -c falltool -n "__fish_falltool_using_subcommand fl-sim" -s h -l help -d 'Print help (see more with \'--help\')'
complete -c falltool -n "__fish_falltool_using_subcommand fl-sim" -s V -l version -d 'Print version'
complete -c falltool -n "__fish_falltool_using_subcommand fl-train-local" -l data -d 'sisfall-prep output folder' -r -F
complete -c falltool -n "__fish_falltool_using_subcommand fl-train-local" -l subject -d 'The client: a D_train subject with training windows' -r
complete -c falltool -n "__fish_falltool_using_subcommand fl-train-local" -l global -d 'The global weights this round starts from: a safetensors file, or a folder of NAME.npy files (one per tensor)' -r -F
complete -c falltool -n "__fish_falltool_using_subcommand fl-train-local" -l round -d 'The FL round (1-based), as fl-sim counts them' -r
complete -c falltool -n "__fish_falltool_using_subcommand fl-train-local" -l out -d 'Output folder' -r -F
complete -c falltool -n "__fish_falltool_using_subcommand fl-train-local" -l local-epochs -d 'Local epochs' -r
complete -c falltool -n "__fish_falltool_using_subcommand fl-train-local" -l batch-size -d 'Minibatch size' -r
complete -c falltool -n "__fish_falltool_using_subcommand fl-train-local" -l learning-rate -d 'Adam learning rate' -r
complete -c falltool -n "__fish_falltool_using_subcommand fl-train-local" -l seed -d 'The run\'s seed (fl-sim\'s --seed)' -r
complete -c falltool -n "__fish_falltool_using_subcommand fl-train-local" -l l2 -d 'L2 coefficient on the LSTM input kernels' -r
complete -c falltool -n "__fish_falltool_using_subcommand fl-train-local" -l lstm-units -d 'Units of the outer LSTM layers' -r
complete -c falltool -n "__fish_falltool_using_subcommand fl-train-local" -l latent-units -d 'Units of the latent LSTM layer' -r
complete -c falltool -n "__fish_falltool_using_subcommand fl-train-local" -l proximal-mu -d 'FedProx\'s μ: add μ/2 · ‖w − w_global‖² to the local loss (0: FedAvg)' -r
complete -c falltool -n "__fish_falltool_using_subcommand fl-train-local" -l autoencoder-windows -d 'Which D_train windows train: adl or all' -r -f -a "adl\t'The ADL windows (the paper; the authors\' Flower App and paper-era CL)'
all\t'Every window, falls included (the authors\' CL at HEAD)'"
complete -c falltool -n "__fish_falltool_using_subcommand fl-train-local" -l init -d 'Write the initial global weights (fl-sim\'s, for --seed) instead of training'
complete -c falltool -n "__fish_falltool_using_subcommand fl-train-local" -l evaluate -d 'Train nothing: write the --global weights\' reconstruction MSE on the client\'s windows'
complete -c falltool -n "__fish_falltool_using_subcommand fl-train-local" -l npy -d 'Also write the weights as OUT/arrays/NAME.npy, one per tensor'
complete -c falltool -n "__fish_falltool_using_subcommand fl-train-local" -l force -d 'Replace an existing --out folder'
complete -c falltool -n "__fish_falltool_using_subcommand fl-train-local" -l json -d 'Print a machine-readable JSON summary on stdout instead of a table'
complete -c falltool -n "__fish_falltool_using_subcommand fl-train-local" -s q -l quiet -d 'No progress bars or informational messages on stderr (warnings and errors remain)'
complete -c falltool -n "__fish_falltool_using_subcommand fl-train-local" -s h -l help -d 'Print help (see more with \'--help\')'
complete -c falltool -n "__fish_falltool_using_subcommand fl-train-local" -s V -l version -d 'Print version'
complete -c falltool -n "__fish_falltool_using_subcommand fl-client" -l superlink -d 'The SuperLink, HOST:PORT: its one HTTP port (flower-superlink --host/--port), the address a Python SuperNode\'s --superlink takes' -r
complete -c falltool -n "__fish_falltool_using_subcommand fl-client" -l root-certificates -d 'TLS, trusting the CA certificates in this PEM file instead of the system\'s store' -r -F
complete -c falltool -n "__fish_falltool_using_subcommand fl-client" -l key -d 'The node\'s private key, kept across starts (created when missing); the node comes back with it and never unregisters it. Needs TLS, as flwr\'s --auth-supernode-private-key does. Without --key: a fresh key for this start, registered and unregistered again on leaving, as flwr\'s SuperNode does without keys' -r -F
complete -c falltool -n "__fish_falltool_using_subcommand fl-client" -l data -d 'sisfall-prep output folder' -r -F
complete -c falltool -n "__fish_falltool_using_subcommand fl-client" -l subject -d 'The client: a D_train subject with training windows' -r
complete -c falltool -n "__fish_falltool_using_subcommand fl-client" -l max-rounds -d 'Leave after answering this many train messages' -r
complete -c falltool -n "__fish_falltool_using_subcommand fl-client" -l heartbeat-interval -d 'Time between heartbeats, with its unit (30s, 1min; a bare number is seconds; flwr accepts 10 s to 1800 s)' -r
complete -c falltool -n "__fish_falltool_using_subcommand fl-client" -l max-wait -d 'Give up on an unreachable SuperLink after this long, with its unit (60s, 10min; a bare number is seconds). Without it (and without --max-retries) the node retries forever, backing off from 0.25 s to 8 s between tries, as flwr\'s SuperNode does' -r
complete -c falltool -n "__fish_falltool_using_subcommand fl-client" -l max-retries -d 'Give up on an unreachable SuperLink after this many retries of one request' -r
complete -c falltool -n "__fish_falltool_using_subcommand fl-client" -l threads -d 'Threads the node computes with (training and evaluating; at least 1). One keeps the node\'s memory to one evaluation batch at a time and leaves the device\'s other cores to the rest of the home\'s work; the updates are the same for any number' -r
complete -c falltool -n "__fish_falltool_using_subcommand fl-client" -l out -d 'Write messages.json and a manifest here when the node leaves' -r -F
complete -c falltool -n "__fish_falltool_using_subcommand fl-client" -l insecure -d 'Plain HTTP (a trusted network or loopback). Without it the node speaks TLS (cargo feature flower-tls), trusting --root-certificates or else the system\'s CA store'
complete -c falltool -n "__fish_falltool_using_subcommand fl-client" -l exit-when-run-finished -d 'Leave when the run last answered has finished'
complete -c falltool -n "__fish_falltool_using_subcommand fl-client" -l force -d 'Replace an existing --out folder'
complete -c falltool -n "__fish_falltool_using_subcommand fl-client" -l json -d 'Print a machine-readable JSON summary on stdout instead of a table'
complete -c falltool -n "__fish_falltool_using_subcommand fl-client" -s q -l quiet -d 'No progress bars or informational messages on stderr (warnings and errors remain)'
complete -c falltool -n "__fish_falltool_using_subcommand fl-client" -s h -l help -d 'Print help'
complete -c falltool -n "__fish_falltool_using_subcommand fl-client" -s V -l version -d 'Print version'
complete -c falltool -n "__fish_falltool_using_subcommand bag-to-fingerprint" -l bag -d 'The bag: a rosbag2 folder, or a .mcap or .db3 file' -r -F
complete -c falltool -n "__fish_falltool_using_subcommand bag-to-fingerprint" -l out -d 'The fingerprint CSV to write (with FILE.anchors.json and FILE.manifest.json beside it)' -r -F
complete -c falltool -n "__fish_falltool_using_subcommand bag-to-fingerprint" -l poses-csv -d 'Also (or only) write every decoded odometry pose and map→odom transform to this CSV' -r -F
complete -c falltool -n "__fish_falltool_using_subcommand bag-to-fingerprint" -l odom-topic -d 'Odometry topic (nav_msgs/msg/Odometry, or a PoseStamped / PoseWithCovarianceStamped)' -r
complete -c falltool -n "__fish_falltool_using_subcommand bag-to-fingerprint" -l tf-topic -d 'TF topic carrying map→odom (the drift SLAM publishes), composed with the odometry; "none": map = odom. pipeline-run also reads a recording without the topic as map = odom' -r
complete -c falltool -n "__fish_falltool_using_subcommand bag-to-fingerprint" -l map-frame -d 'Map frame id of the drift transform' -r
complete -c falltool -n "__fish_falltool_using_subcommand bag-to-fingerprint" -l odom-frame -d 'Odometry frame id of the drift transform' -r
complete -c falltool -n "__fish_falltool_using_subcommand bag-to-fingerprint" -l rssi-topic -d 'RSSI topic (any CDR message type the bag defines; in pipeline-run also a std_msgs/msg/String holding a JSON object of dBm by anchor id)' -r
complete -c falltool -n "__fish_falltool_using_subcommand bag-to-fingerprint" -l rssi-id-field -d 'Field path of the anchor id (MAC) in the RSSI message; `[]` reads every element of an array, for messages with several anchors (readings[].mac)' -r
complete -c falltool -n "__fish_falltool_using_subcommand bag-to-fingerprint" -l rssi-value-field -d 'Field path of the RSSI value in dBm (`rssi` for one anchor per message)' -r
complete -c falltool -n "__fish_falltool_using_subcommand bag-to-fingerprint" -l rssi-stamp-field -d 'Field path of the RSSI message\'s stamp (used with --time header)' -r
complete -c falltool -n "__fish_falltool_using_subcommand bag-to-fingerprint" -l time -d 'Time base: header (measurement time, header.stamp) or log (recorder receive time)' -r -f -a "header\t'`header.stamp`: when the measurement was taken, on the publisher\'s (ROS) clock'
log\t'The recorder\'s receive time (rosbag2 / MCAP log time, wall clock)'"
complete -c falltool -n "__fish_falltool_using_subcommand bag-to-fingerprint" -l align -d 'Alignment method' -r -f -a "dtw\t'DTW on the timestamp sequences, as the paper does'
nearest\t'As-of join (pandas merge_asof) within --tolerance'
interp\t'tf2-style interpolation at the RSSI time (linear translation, slerp rotation)'"
complete -c falltool -n "__fish_falltool_using_subcommand bag-to-fingerprint" -l dtw-window -d 'Sakoe–Chiba window for DTW in samples (dtaidistance\'s `window`); default: full matrix' -r
complete -c falltool -n "__fish_falltool_using_subcommand bag-to-fingerprint" -l dtw-max-cells -d 'Largest DTW band (cells, one byte each) before refusing' -r
complete -c falltool -n "__fish_falltool_using_subcommand bag-to-fingerprint" -l tolerance -d '--align nearest: how near in time a counterpart must lie, with its unit (500ms, 0.5s; a bare number is seconds)' -r
complete -c falltool -n "__fish_falltool_using_subcommand bag-to-fingerprint" -l direction -d '--align nearest: which counterpart (pandas merge_asof direction)' -r -f -a "backward\t''
forward\t''
nearest\t''"
complete -c falltool -n "__fish_falltool_using_subcommand bag-to-fingerprint" -l fill -d 'Write this value (the paper uses -100 dBm) instead of NaN for anchors not heard' -r
complete -c falltool -n "__fish_falltool_using_subcommand bag-to-fingerprint" -l anchors-from -d 'Reuse the anchor order of an existing FILE.anchors.json (new anchors are appended)' -r -F
complete -c falltool -n "__fish_falltool_using_subcommand bag-to-fingerprint" -l force -d 'Replace existing outputs'
complete -c falltool -n "__fish_falltool_using_subcommand bag-to-fingerprint" -l json -d 'Print a machine-readable JSON summary on stdout instead of a table'
complete -c falltool -n "__fish_falltool_using_subcommand bag-to-fingerprint" -s q -l quiet -d 'No progress bars or informational messages on stderr (warnings and errors remain)'
complete -c falltool -n "__fish_falltool_using_subcommand bag-to-fingerprint" -s h -l help -d 'Print help (see more with \'--help\')'
complete -c falltool -n "__fish_falltool_using_subcommand bag-to-fingerprint" -s V -l version -d 'Print version'
complete -c falltool -n "__fish_falltool_using_subcommand heatmap" -l fingerprint -d 'Fingerprint CSV (bag-to-fingerprint\'s output, or any table with --x-col/--y-col/--rssi-cols)' -r -F
complete -c falltool -n "__fish_falltool_using_subcommand heatmap" -l map -d 'nav2 map YAML (image, resolution, origin, negate, thresholds, mode)' -r -F
complete -c falltool -n "__fish_falltool_using_subcommand heatmap" -l out -d 'Output folder for the PNGs, blocks.csv, summary.json and manifest.json' -r -F
complete -c falltool -n "__fish_falltool_using_subcommand heatmap" -l block -d 'Block side in map pixels over which RSSI is averaged' -r
complete -c falltool -n "__fish_falltool_using_subcommand heatmap" -l x-col -d 'Position column x [m, map frame] (default X_Pos; train-localizer also tries x)' -r
complete -c falltool -n "__fish_falltool_using_subcommand heatmap" -l y-col -d 'Position column y [m, map frame] (default Y_Pos; train-localizer also tries y)' -r
complete -c falltool -n "__fish_falltool_using_subcommand heatmap" -l rssi-cols -d 'RSSI (anchor) columns, comma-separated names or globs (* and ?, e.g. rssi_*), in the order that becomes the anchor -> column map. Default: heatmap, the anchor columns of a bag-to-fingerprint table; train-localizer, every column but the position, time and session columns' -r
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
complete -c falltool -n "__fish_falltool_using_subcommand train-localizer; and not __fish_seen_subcommand_from predict help" -l fingerprint -d 'Fingerprint CSV to train on (bag-to-fingerprint\'s format or any CSV with a column map)' -r -F
complete -c falltool -n "__fish_falltool_using_subcommand train-localizer; and not __fish_seen_subcommand_from predict help" -l out -d 'Output folder' -r -F
complete -c falltool -n "__fish_falltool_using_subcommand train-localizer; and not __fish_seen_subcommand_from predict help" -l predict -d 'Deprecated spelling of `predict --input CSV` (with --model; --out is then a file)' -r -F
complete -c falltool -n "__fish_falltool_using_subcommand train-localizer; and not __fish_seen_subcommand_from predict help" -l model -d 'Deprecated spelling of `predict --model DIR`' -r -F
complete -c falltool -n "__fish_falltool_using_subcommand train-localizer; and not __fish_seen_subcommand_from predict help" -l x-col -d 'Position column x [m, map frame] (default X_Pos; train-localizer also tries x)' -r
complete -c falltool -n "__fish_falltool_using_subcommand train-localizer; and not __fish_seen_subcommand_from predict help" -l y-col -d 'Position column y [m, map frame] (default Y_Pos; train-localizer also tries y)' -r
complete -c falltool -n "__fish_falltool_using_subcommand train-localizer; and not __fish_seen_subcommand_from predict help" -l rssi-cols -d 'RSSI (anchor) columns, comma-separated names or globs (* and ?, e.g. rssi_*), in the order that becomes the anchor -> column map. Default: heatmap, the anchor columns of a bag-to-fingerprint table; train-localizer, every column but the position, time and session columns' -r
complete -c falltool -n "__fish_falltool_using_subcommand train-localizer; and not __fish_seen_subcommand_from predict help" -l missing-value -d 'Treat this RSSI value as "no reading" (e.g. -100 for a table written with --fill -100)' -r
complete -c falltool -n "__fish_falltool_using_subcommand train-localizer; and not __fish_seen_subcommand_from predict help" -l group-col -d 'Session column for leave-one-session-out' -r
complete -c falltool -n "__fish_falltool_using_subcommand train-localizer; and not __fish_seen_subcommand_from predict help" -l group-gap -d 'Derive sessions from the time column: a new session starts after a gap longer than this DURATION, with its unit (60s, 500ms, 2min; a bare number is seconds). The time column is read in --time-unit' -r
complete -c falltool -n "__fish_falltool_using_subcommand train-localizer; and not __fish_seen_subcommand_from predict help" -l time-col -d 'Time column for --group-gap (default Timestamp, else ts); excluded from the RSSI columns' -r
complete -c falltool -n "__fish_falltool_using_subcommand train-localizer; and not __fish_seen_subcommand_from predict help" -l time-unit -d 'Unit of the time column' -r -f -a "s\t''
ms\t''
us\t''
ns\t''"
complete -c falltool -n "__fish_falltool_using_subcommand train-localizer; and not __fish_seen_subcommand_from predict help" -l missing-rssi -d 'RSSI [dBm] substituted for a missing reading' -r
complete -c falltool -n "__fish_falltool_using_subcommand train-localizer; and not __fish_seen_subcommand_from predict help" -l models -d 'Models to compare (comma-separated): svr, random-forest, decision-tree, mlp, gradient-boosting, gaussian-process, or all' -r
complete -c falltool -n "__fish_falltool_using_subcommand train-localizer; and not __fish_seen_subcommand_from predict help" -l features -d 'Feature sets: raw, with-new-features (or new), or both' -r
complete -c falltool -n "__fish_falltool_using_subcommand train-localizer; and not __fish_seen_subcommand_from predict help" -l test-fraction -d 'Fraction of rows in the hold-out test part' -r
complete -c falltool -n "__fish_falltool_using_subcommand train-localizer; and not __fish_seen_subcommand_from predict help" -l seed -d 'Seed for the split, the forest, boosting subsamples, the MLP and the GP subsets' -r
complete -c falltool -n "__fish_falltool_using_subcommand train-localizer; and not __fish_seen_subcommand_from predict help" -l select -d 'Save this model instead of the best: MODEL or MODEL:FEATURES (e.g. random-forest:new)' -r
complete -c falltool -n "__fish_falltool_using_subcommand train-localizer; and not __fish_seen_subcommand_from predict help" -l threads -d 'Worker threads for the parallel fits, at least 1 (default: all cores, also the most it takes); results do not depend on it' -r
complete -c falltool -n "__fish_falltool_using_subcommand train-localizer; and not __fish_seen_subcommand_from predict help" -l svr-c -d 'SVR regularisation C' -r
complete -c falltool -n "__fish_falltool_using_subcommand train-localizer; and not __fish_seen_subcommand_from predict help" -l svr-epsilon -d 'SVR epsilon-tube width [m]' -r
complete -c falltool -n "__fish_falltool_using_subcommand train-localizer; and not __fish_seen_subcommand_from predict help" -l svr-gamma -d 'SVR RBF gamma (default: \'scale\' = 1 / (features x input variance))' -r
complete -c falltool -n "__fish_falltool_using_subcommand train-localizer; and not __fish_seen_subcommand_from predict help" -l rf-trees -d 'Random-forest trees' -r
complete -c falltool -n "__fish_falltool_using_subcommand train-localizer; and not __fish_seen_subcommand_from predict help" -l rf-max-features -d 'Random-forest features tried per split (default: all, scikit-learn\'s regression default)' -r
complete -c falltool -n "__fish_falltool_using_subcommand train-localizer; and not __fish_seen_subcommand_from predict help" -l max-depth -d 'Random-forest and decision-tree maximum depth (default: unlimited)' -r
complete -c falltool -n "__fish_falltool_using_subcommand train-localizer; and not __fish_seen_subcommand_from predict help" -l min-samples-leaf -d 'Minimum samples per leaf (forest, tree, boosting)' -r
complete -c falltool -n "__fish_falltool_using_subcommand train-localizer; and not __fish_seen_subcommand_from predict help" -l mlp-hidden -d 'MLP hidden layer sizes, comma-separated' -r
complete -c falltool -n "__fish_falltool_using_subcommand train-localizer; and not __fish_seen_subcommand_from predict help" -l mlp-alpha -d 'MLP L2 penalty alpha' -r
complete -c falltool -n "__fish_falltool_using_subcommand train-localizer; and not __fish_seen_subcommand_from predict help" -l mlp-learning-rate -d 'MLP Adam learning rate' -r
complete -c falltool -n "__fish_falltool_using_subcommand train-localizer; and not __fish_seen_subcommand_from predict help" -l mlp-epochs -d 'MLP maximum epochs' -r
complete -c falltool -n "__fish_falltool_using_subcommand train-localizer; and not __fish_seen_subcommand_from predict help" -l mlp-batch -d 'MLP mini-batch size' -r
complete -c falltool -n "__fish_falltool_using_subcommand train-localizer; and not __fish_seen_subcommand_from predict help" -l gb-trees -d 'Gradient-boosting rounds per axis' -r
complete -c falltool -n "__fish_falltool_using_subcommand train-localizer; and not __fish_seen_subcommand_from predict help" -l gb-learning-rate -d 'Gradient-boosting learning rate' -r
complete -c falltool -n "__fish_falltool_using_subcommand train-localizer; and not __fish_seen_subcommand_from predict help" -l gb-max-depth -d 'Gradient-boosting tree depth' -r
complete -c falltool -n "__fish_falltool_using_subcommand train-localizer; and not __fish_seen_subcommand_from predict help" -l gb-subsample -d 'Gradient-boosting row subsample per round' -r
complete -c falltool -n "__fish_falltool_using_subcommand train-localizer; and not __fish_seen_subcommand_from predict help" -l gp-fit-subset -d 'GP: training points the likelihood is maximised on' -r
complete -c falltool -n "__fish_falltool_using_subcommand train-localizer; and not __fish_seen_subcommand_from predict help" -l gp-max-train -d 'GP: most training points of the final solve (a seeded subset beyond that)' -r
complete -c falltool -n "__fish_falltool_using_subcommand train-localizer; and not __fish_seen_subcommand_from predict help" -l force -d 'Replace an existing output'
complete -c falltool -n "__fish_falltool_using_subcommand train-localizer; and not __fish_seen_subcommand_from predict help" -l json -d 'Print a machine-readable JSON summary on stdout instead of a table'
complete -c falltool -n "__fish_falltool_using_subcommand train-localizer; and not __fish_seen_subcommand_from predict help" -s q -l quiet -d 'No progress bars or informational messages on stderr (warnings and errors remain)'
complete -c falltool -n "__fish_falltool_using_subcommand train-localizer; and not __fish_seen_subcommand_from predict help" -s h -l help -d 'Print help'
complete -c falltool -n "__fish_falltool_using_subcommand train-localizer; and not __fish_seen_subcommand_from predict help" -s V -l version -d 'Print version'
complete -c falltool -n "__fish_falltool_using_subcommand train-localizer; and not __fish_seen_subcommand_from predict help" -f -a "predict" -d 'Localize RSSI rows with a saved model (OUT/model of a training run)'
complete -c falltool -n "__fish_falltool_using_subcommand train-localizer; and not __fish_seen_subcommand_from predict help" -f -a "help" -d 'Print this message or the help of the given subcommand(s)'
complete -c falltool -n "__fish_falltool_using_subcommand train-localizer; and __fish_seen_subcommand_from predict" -l model -d 'Saved model folder (OUT/model of a training run)' -r -F
complete -c falltool -n "__fish_falltool_using_subcommand train-localizer; and __fish_seen_subcommand_from predict" -l input -d 'RSSI rows to localize (columns named by the model\'s anchor ids)' -r -F
complete -c falltool -n "__fish_falltool_using_subcommand train-localizer; and __fish_seen_subcommand_from predict" -l out -d 'Predictions CSV (with PRED.csv.manifest.json beside it); default: print them' -r -F
complete -c falltool -n "__fish_falltool_using_subcommand train-localizer; and __fish_seen_subcommand_from predict" -l x-col -d 'Position column x [m, map frame] (default X_Pos; train-localizer also tries x)' -r
complete -c falltool -n "__fish_falltool_using_subcommand train-localizer; and __fish_seen_subcommand_from predict" -l y-col -d 'Position column y [m, map frame] (default Y_Pos; train-localizer also tries y)' -r
complete -c falltool -n "__fish_falltool_using_subcommand train-localizer; and __fish_seen_subcommand_from predict" -l rssi-cols -d 'RSSI (anchor) columns, comma-separated names or globs (* and ?, e.g. rssi_*), in the order that becomes the anchor -> column map. Default: heatmap, the anchor columns of a bag-to-fingerprint table; train-localizer, every column but the position, time and session columns' -r
complete -c falltool -n "__fish_falltool_using_subcommand train-localizer; and __fish_seen_subcommand_from predict" -l missing-value -d 'Treat this RSSI value as "no reading" (e.g. -100 for a table written with --fill -100)' -r
complete -c falltool -n "__fish_falltool_using_subcommand train-localizer; and __fish_seen_subcommand_from predict" -l force -d 'Replace an existing output'
complete -c falltool -n "__fish_falltool_using_subcommand train-localizer; and __fish_seen_subcommand_from predict" -l json -d 'Print a machine-readable JSON summary on stdout instead of a table'
complete -c falltool -n "__fish_falltool_using_subcommand train-localizer; and __fish_seen_subcommand_from predict" -s q -l quiet -d 'No progress bars or informational messages on stderr (warnings and errors remain)'
complete -c falltool -n "__fish_falltool_using_subcommand train-localizer; and __fish_seen_subcommand_from predict" -s h -l help -d 'Print help'
complete -c falltool -n "__fish_falltool_using_subcommand train-localizer; and __fish_seen_subcommand_from predict" -s V -l version -d 'Print version'
complete -c falltool -n "__fish_falltool_using_subcommand train-localizer; and __fish_seen_subcommand_from help" -f -a "predict" -d 'Localize RSSI rows with a saved model (OUT/model of a training run)'
complete -c falltool -n "__fish_falltool_using_subcommand train-localizer; and __fish_seen_subcommand_from help" -f -a "help" -d 'Print this message or the help of the given subcommand(s)'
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
complete -c falltool -n "__fish_falltool_using_subcommand eval-vision" -l threads -d 'ONNX Runtime intra-op threads (0: its default; more than the CPUs are capped)' -r
complete -c falltool -n "__fish_falltool_using_subcommand eval-vision" -l limit -d 'Evaluate only the first N images of the split (sorted by path); with --multi-stage also of the train split' -r
complete -c falltool -n "__fish_falltool_using_subcommand eval-vision" -l train-split -d 'The train split for --multi-stage' -r
complete -c falltool -n "__fish_falltool_using_subcommand eval-vision" -l seed -d 'Seed of the multi-stage classifiers' -r
complete -c falltool -n "__fish_falltool_using_subcommand eval-vision" -l multi-stage -d 'Multi-stage mode (paper §"Multi Stage Detection"): each --model is a COCO detector; its boxes at --conf on the train split and on --split become extract_features vectors and random forest, logistic regression, gradient boosting and SVM classifiers are trained on train and reported on --split (image label: fallen if any person is fallen). No end-to-end detection metrics are computed in this mode'
complete -c falltool -n "__fish_falltool_using_subcommand eval-vision" -l force -d 'Replace an existing --out folder'
complete -c falltool -n "__fish_falltool_using_subcommand eval-vision" -l json -d 'Print a machine-readable JSON summary on stdout instead of a table'
complete -c falltool -n "__fish_falltool_using_subcommand eval-vision" -s q -l quiet -d 'No progress bars or informational messages on stderr (warnings and errors remain)'
complete -c falltool -n "__fish_falltool_using_subcommand eval-vision" -s h -l help -d 'Print help (see more with \'--help\')'
complete -c falltool -n "__fish_falltool_using_subcommand eval-vision" -s V -l version -d 'Print version'
complete -c falltool -n "__fish_falltool_using_subcommand pipeline-run" -l scenario -d 'A scenario folder (with scenario.json), or a folder of scenario folders' -r -F
complete -c falltool -n "__fish_falltool_using_subcommand pipeline-run" -l bag -d 'A trial recording instead: a rosbag2 folder, an .mcap or .db3 file, or a folder of them (each replayed as one scenario, in name order)' -r -F
complete -c falltool -n "__fish_falltool_using_subcommand pipeline-run" -l imu-topic -d 'IMU topic (sensor_msgs/msg/Imu, m/s² and rad/s)' -r
complete -c falltool -n "__fish_falltool_using_subcommand pipeline-run" -l rssi-topic -d 'RSSI topic (any CDR message type the bag defines; in pipeline-run also a std_msgs/msg/String holding a JSON object of dBm by anchor id)' -r
complete -c falltool -n "__fish_falltool_using_subcommand pipeline-run" -l rssi-id-field -d 'Field path of the anchor id (MAC) in the RSSI message; `[]` reads every element of an array, for messages with several anchors (readings[].mac)' -r
complete -c falltool -n "__fish_falltool_using_subcommand pipeline-run" -l rssi-value-field -d 'Field path of the RSSI value in dBm (`rssi` for one anchor per message)' -r
complete -c falltool -n "__fish_falltool_using_subcommand pipeline-run" -l rssi-stamp-field -d 'Field path of the RSSI message\'s stamp (used with --time header)' -r
complete -c falltool -n "__fish_falltool_using_subcommand pipeline-run" -l odom-topic -d 'The robot\'s odometry (nav_msgs/msg/Odometry, odom → base_link); "none", or a recording without the topic: the robot is simulated on the map' -r
complete -c falltool -n "__fish_falltool_using_subcommand pipeline-run" -l tf-topic -d 'TF topic carrying map→odom (the drift SLAM publishes), composed with the odometry; "none": map = odom. pipeline-run also reads a recording without the topic as map = odom' -r
complete -c falltool -n "__fish_falltool_using_subcommand pipeline-run" -l map-frame -d 'Map frame id of the drift transform' -r
complete -c falltool -n "__fish_falltool_using_subcommand pipeline-run" -l odom-frame -d 'Odometry frame id of the drift transform' -r
complete -c falltool -n "__fish_falltool_using_subcommand pipeline-run" -l map-topic -d 'Map topic (nav_msgs/msg/OccupancyGrid); "none": --map only' -r
complete -c falltool -n "__fish_falltool_using_subcommand pipeline-run" -l map -d 'A nav2 map.yaml, used instead of the recording\'s map' -r -F
complete -c falltool -n "__fish_falltool_using_subcommand pipeline-run" -l camera-topic -d 'Camera topic (sensor_msgs/msg/CompressedImage, jpeg or png)' -r
complete -c falltool -n "__fish_falltool_using_subcommand pipeline-run" -l scenario-topic -d 'falltool\'s scenario record (std_msgs/msg/String: name, robot, ground truth); "none"' -r
complete -c falltool -n "__fish_falltool_using_subcommand pipeline-run" -l robot-start -d 'Robot station X,Y (map frame), for recordings without the scenario record' -r
complete -c falltool -n "__fish_falltool_using_subcommand pipeline-run" -l robot-speed-m-s -d 'Robot speed for --robot-start' -r
complete -c falltool -n "__fish_falltool_using_subcommand pipeline-run" -l robot-timeout-s -d 'Robot trip time-out for --robot-start' -r
complete -c falltool -n "__fish_falltool_using_subcommand pipeline-run" -l packet-s -d 'Seconds of IMU samples per wearable packet, for recordings without the scenario record' -r
complete -c falltool -n "__fish_falltool_using_subcommand pipeline-run" -l record -d 'Also write each scenario\'s trial recording (its inputs and the robot\'s trips) to OUT/recordings/STORAGE/NAME/, in these storages (mcap, sqlite3; comma-separated)' -r -f -a "mcap\t''
sqlite3\t''"
complete -c falltool -n "__fish_falltool_using_subcommand pipeline-run" -l run-storage -d 'Storage of the run\'s own recording, OUT/run/NAME/ (mcap or sqlite3)' -r -f -a "mcap\t''
sqlite3\t''"
complete -c falltool -n "__fish_falltool_using_subcommand pipeline-run" -l rssi-layout -d 'How the recordings publish RSSI: ble-scan (ble_survey_msgs/msg/BleScan, as sample-data/ble-bag) or json-string (std_msgs/msg/String with a JSON object)' -r -f -a "ble-scan\t''
json-string\t''"
complete -c falltool -n "__fish_falltool_using_subcommand pipeline-run" -l out -d 'Output folder' -r -F
complete -c falltool -n "__fish_falltool_using_subcommand pipeline-run" -l detector -d 'fl-sim\'s model folder (or its output folder)' -r -F
complete -c falltool -n "__fish_falltool_using_subcommand pipeline-run" -l localizer -d 'train-localizer\'s model folder (or its output folder)' -r -F
complete -c falltool -n "__fish_falltool_using_subcommand pipeline-run" -l vision-model -d 'End-to-end fallen-person detector (ONNX)' -r -F
complete -c falltool -n "__fish_falltool_using_subcommand pipeline-run" -l backend -d 'Inference engine for the vision model' -r -f -a "auto\t'ONNX Runtime when its library can be found, tract otherwise'
ort\t'ONNX Runtime (error if its library cannot be found or loaded)'
tract\t'tract (pure Rust)'"
complete -c falltool -n "__fish_falltool_using_subcommand pipeline-run" -l shared -d 'Where `shared:` paths in scenarios point (default: $FALLTOOL_SHARED)' -r -F
complete -c falltool -n "__fish_falltool_using_subcommand pipeline-run" -l stage2-features -d 'Multi-stage vision (the paper\'s second configuration): --vision-model is then a COCO detector, and each frame\'s person/chair/bed/couch boxes become eval-vision\'s 13 scene features, classified by --stage2-classifier trained on this file (eval-vision --multi-stage writes it as OUT/MODEL/features_TRAIN.csv)' -r -F
complete -c falltool -n "__fish_falltool_using_subcommand pipeline-run" -l stage2-model -d 'Multi-stage vision with a classifier eval-vision --multi-stage saved (OUT/MODEL/classifier_KIND.json) instead of one trained on --stage2-features' -r -F
complete -c falltool -n "__fish_falltool_using_subcommand pipeline-run" -l stage2-classifier -d 'The multi-stage classifier (trained on --stage2-features with --seed)' -r -f -a "random-forest\t''
logistic-regression\t''
gradient-boosting\t''
svm\t''"
complete -c falltool -n "__fish_falltool_using_subcommand pipeline-run" -l seed -d 'Seed of the multi-stage classifier' -r
complete -c falltool -n "__fish_falltool_using_subcommand pipeline-run" -l conf -d 'Detections below this score are ignored (the detector\'s confidence threshold)' -r
complete -c falltool -n "__fish_falltool_using_subcommand pipeline-run" -l fallen-classes -d 'Vision classes that mean a fallen person (comma-separated, case-insensitive)' -r
complete -c falltool -n "__fish_falltool_using_subcommand pipeline-run" -l person-classes -d 'Vision classes that mean a person who has not fallen' -r
complete -c falltool -n "__fish_falltool_using_subcommand pipeline-run" -l k -d 'Positive windows among the last --n that fire a trigger' -r
complete -c falltool -n "__fish_falltool_using_subcommand pipeline-run" -l n -d 'Windows the debouncer looks back over' -r
complete -c falltool -n "__fish_falltool_using_subcommand pipeline-run" -l threshold -d 'A window is positive when its fall probability is at least this' -r
complete -c falltool -n "__fish_falltool_using_subcommand pipeline-run" -l refractory-s -d 'After a trigger, no other trigger for this long' -r
complete -c falltool -n "__fish_falltool_using_subcommand pipeline-run" -l rssi-window-s -d 'How long the wearable scans RSSI after a trigger' -r
complete -c falltool -n "__fish_falltool_using_subcommand pipeline-run" -l inflation-radius-m -d 'Obstacle inflation for the planner, metres' -r
complete -c falltool -n "__fish_falltool_using_subcommand pipeline-run" -l vision-fps -d 'Frames per second the vision stage processes (the paper: 2)' -r
complete -c falltool -n "__fish_falltool_using_subcommand pipeline-run" -l arrival-watch-s -d 'How long the robot looks after arriving' -r
complete -c falltool -n "__fish_falltool_using_subcommand pipeline-run" -l confirm-frames -d 'Frames showing a fallen person needed to confirm' -r
complete -c falltool -n "__fish_falltool_using_subcommand pipeline-run" -l policy -d 'What to do when navigation fails or nothing is seen: strict (drop) or escalate (an unconfirmed alert)' -r
complete -c falltool -n "__fish_falltool_using_subcommand pipeline-run" -l match-before-s -d 'A trigger matches a fall from this long before the true fall time…' -r
complete -c falltool -n "__fish_falltool_using_subcommand pipeline-run" -l match-after-s -d '…to this long after it' -r
complete -c falltool -n "__fish_falltool_using_subcommand pipeline-run" -l min-recall -d 'Exit 1 unless the recall over fall scenarios is at least this' -r
complete -c falltool -n "__fish_falltool_using_subcommand pipeline-run" -l max-false-alarms-per-hour -d 'Exit 1 if false alarms per hour of non-fall recording exceed this' -r
complete -c falltool -n "__fish_falltool_using_subcommand pipeline-run" -l no-passthrough -d 'Leave the input topics out of OUT/run/NAME/ (only falltool\'s own topics)'
complete -c falltool -n "__fish_falltool_using_subcommand pipeline-run" -l force -d 'Replace an existing --out folder'
complete -c falltool -n "__fish_falltool_using_subcommand pipeline-run" -l allow-unknown -d 'Let the planner cross unknown cells'
complete -c falltool -n "__fish_falltool_using_subcommand pipeline-run" -l json -d 'Print a machine-readable JSON summary on stdout instead of a table'
complete -c falltool -n "__fish_falltool_using_subcommand pipeline-run" -s q -l quiet -d 'No progress bars or informational messages on stderr (warnings and errors remain)'
complete -c falltool -n "__fish_falltool_using_subcommand pipeline-run" -s h -l help -d 'Print help (see more with \'--help\')'
complete -c falltool -n "__fish_falltool_using_subcommand pipeline-run" -s V -l version -d 'Print version'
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
complete -c falltool -n "__fish_falltool_using_subcommand help; and not __fish_seen_subcommand_from sisfall-prep fl-sim fl-train-local fl-client bag-to-fingerprint heatmap train-localizer yolo-convert eval-vision pipeline-run combine-reliability help" -f -a "sisfall-prep" -d 'Turn the raw SisFall dataset into labelled, split, normalised windows for fl-sim'
complete -c falltool -n "__fish_falltool_using_subcommand help; and not __fish_seen_subcommand_from sisfall-prep fl-sim fl-train-local fl-client bag-to-fingerprint heatmap train-localizer yolo-convert eval-vision pipeline-run combine-reliability help" -f -a "fl-sim" -d 'Train the paper\'s semi-supervised fall detector (LSTM autoencoder, federated or central, then a classifier on the frozen encoder) and evaluate it on the users\' data D'
complete -c falltool -n "__fish_falltool_using_subcommand help; and not __fish_seen_subcommand_from sisfall-prep fl-sim fl-train-local fl-client bag-to-fingerprint heatmap train-localizer yolo-convert eval-vision pipeline-run combine-reliability help" -f -a "fl-train-local" -d 'Train one FL client for one round, exactly as fl-sim trains it: --local-epochs epochs on --subject\'s D_train ADL windows from the --global weights, a fresh Adam, and the random stream fl-sim gives that client in that round (seeded by --seed, --round and the client\'s index among fl-sim\'s clients). FedAvg of such updates, weighted by num_examples, is fl-sim\'s round. --init writes the global weights fl-sim starts from instead; --evaluate only measures the --global weights\' reconstruction error on the client\'s windows'
complete -c falltool -n "__fish_falltool_using_subcommand help; and not __fish_seen_subcommand_from sisfall-prep fl-sim fl-train-local fl-client bag-to-fingerprint heatmap train-localizer yolo-convert eval-vision pipeline-run combine-reliability help" -f -a "fl-client" -d 'Join a Flower SuperLink as a SuperNode and train the paper\'s autoencoder on one subject\'s windows: register and activate the node\'s key, heartbeat, answer each train message with a local step (fl-train-local\'s) and each evaluate message with the reconstruction MSE'
complete -c falltool -n "__fish_falltool_using_subcommand help; and not __fish_seen_subcommand_from sisfall-prep fl-sim fl-train-local fl-client bag-to-fingerprint heatmap train-localizer yolo-convert eval-vision pipeline-run combine-reliability help" -f -a "bag-to-fingerprint" -d 'Build the paper\'s RSSI fingerprint table from a ROS 2 bag'
complete -c falltool -n "__fish_falltool_using_subcommand help; and not __fish_seen_subcommand_from sisfall-prep fl-sim fl-train-local fl-client bag-to-fingerprint heatmap train-localizer yolo-convert eval-vision pipeline-run combine-reliability help" -f -a "heatmap" -d 'Draw an RSSI heatmap per anchor over an occupancy map'
complete -c falltool -n "__fish_falltool_using_subcommand help; and not __fish_seen_subcommand_from sisfall-prep fl-sim fl-train-local fl-client bag-to-fingerprint heatmap train-localizer yolo-convert eval-vision pipeline-run combine-reliability help" -f -a "train-localizer" -d 'Train and compare BLE RSSI localizers (the paper\'s Table of six models, with and without new features) and save the best for pipeline-run; `predict` applies a saved model'
complete -c falltool -n "__fish_falltool_using_subcommand help; and not __fish_seen_subcommand_from sisfall-prep fl-sim fl-train-local fl-client bag-to-fingerprint heatmap train-localizer yolo-convert eval-vision pipeline-run combine-reliability help" -f -a "yolo-convert" -d 'Restructure the E-FPDS fallen-person dataset into the Ultralytics YOLO layout'
complete -c falltool -n "__fish_falltool_using_subcommand help; and not __fish_seen_subcommand_from sisfall-prep fl-sim fl-train-local fl-client bag-to-fingerprint heatmap train-localizer yolo-convert eval-vision pipeline-run combine-reliability help" -f -a "eval-vision" -d 'Evaluate YOLO detectors exported to ONNX (paper §"End-to-End YOLO")'
complete -c falltool -n "__fish_falltool_using_subcommand help; and not __fish_seen_subcommand_from sisfall-prep fl-sim fl-train-local fl-client bag-to-fingerprint heatmap train-localizer yolo-convert eval-vision pipeline-run combine-reliability help" -f -a "pipeline-run" -d 'Replay recorded scenarios through the online framework and measure it'
complete -c falltool -n "__fish_falltool_using_subcommand help; and not __fish_seen_subcommand_from sisfall-prep fl-sim fl-train-local fl-client bag-to-fingerprint heatmap train-localizer yolo-convert eval-vision pipeline-run combine-reliability help" -f -a "combine-reliability" -d 'Combine per-stage rates or counts into the serial system\'s recall and false alarms'
complete -c falltool -n "__fish_falltool_using_subcommand help; and not __fish_seen_subcommand_from sisfall-prep fl-sim fl-train-local fl-client bag-to-fingerprint heatmap train-localizer yolo-convert eval-vision pipeline-run combine-reliability help" -f -a "help" -d 'Print this message or the help of the given subcommand(s)'
complete -c falltool -n "__fish_falltool_using_subcommand help; and __fish_seen_subcommand_from train-localizer" -f -a "predict" -d 'Localize RSSI rows with a saved model (OUT/model of a training run)'
