_falltool() {
    local i cur prev opts cmd
    COMPREPLY=()
    if [[ "${BASH_VERSINFO[0]}" -ge 4 ]]; then
        cur="$2"
    else
        cur="${COMP_WORDS[COMP_CWORD]}"
    fi
    prev="$3"
    cmd=""
    opts=""

    for i in "${COMP_WORDS[@]:0:COMP_CWORD}"
    do
        case "${cmd},${i}" in
            ",$1")
                cmd="falltool"
                ;;
            falltool,bag-to-fingerprint)
                cmd="falltool__subcmd__bag__subcmd__to__subcmd__fingerprint"
                ;;
            falltool,combine-reliability)
                cmd="falltool__subcmd__combine__subcmd__reliability"
                ;;
            falltool,eval-vision)
                cmd="falltool__subcmd__eval__subcmd__vision"
                ;;
            falltool,fl-client)
                cmd="falltool__subcmd__fl__subcmd__client"
                ;;
            falltool,fl-sim)
                cmd="falltool__subcmd__fl__subcmd__sim"
                ;;
            falltool,fl-train-local)
                cmd="falltool__subcmd__fl__subcmd__train__subcmd__local"
                ;;
            falltool,heatmap)
                cmd="falltool__subcmd__heatmap"
                ;;
            falltool,help)
                cmd="falltool__subcmd__help"
                ;;
            falltool,pipeline-run)
                cmd="falltool__subcmd__pipeline__subcmd__run"
                ;;
            falltool,sisfall-prep)
                cmd="falltool__subcmd__sisfall__subcmd__prep"
                ;;
            falltool,train-localizer)
                cmd="falltool__subcmd__train__subcmd__localizer"
                ;;
            falltool,yolo-convert)
                cmd="falltool__subcmd__yolo__subcmd__convert"
                ;;
            falltool__subcmd__help,bag-to-fingerprint)
                cmd="falltool__subcmd__help__subcmd__bag__subcmd__to__subcmd__fingerprint"
                ;;
            falltool__subcmd__help,combine-reliability)
                cmd="falltool__subcmd__help__subcmd__combine__subcmd__reliability"
                ;;
            falltool__subcmd__help,eval-vision)
                cmd="falltool__subcmd__help__subcmd__eval__subcmd__vision"
                ;;
            falltool__subcmd__help,fl-client)
                cmd="falltool__subcmd__help__subcmd__fl__subcmd__client"
                ;;
            falltool__subcmd__help,fl-sim)
                cmd="falltool__subcmd__help__subcmd__fl__subcmd__sim"
                ;;
            falltool__subcmd__help,fl-train-local)
                cmd="falltool__subcmd__help__subcmd__fl__subcmd__train__subcmd__local"
                ;;
            falltool__subcmd__help,heatmap)
                cmd="falltool__subcmd__help__subcmd__heatmap"
                ;;
            falltool__subcmd__help,help)
                cmd="falltool__subcmd__help__subcmd__help"
                ;;
            falltool__subcmd__help,pipeline-run)
                cmd="falltool__subcmd__help__subcmd__pipeline__subcmd__run"
                ;;
            falltool__subcmd__help,sisfall-prep)
                cmd="falltool__subcmd__help__subcmd__sisfall__subcmd__prep"
                ;;
            falltool__subcmd__help,train-localizer)
                cmd="falltool__subcmd__help__subcmd__train__subcmd__localizer"
                ;;
            falltool__subcmd__help,yolo-convert)
                cmd="falltool__subcmd__help__subcmd__yolo__subcmd__convert"
                ;;
            falltool__subcmd__help__subcmd__train__subcmd__localizer,predict)
                cmd="falltool__subcmd__help__subcmd__train__subcmd__localizer__subcmd__predict"
                ;;
            falltool__subcmd__train__subcmd__localizer,help)
                cmd="falltool__subcmd__train__subcmd__localizer__subcmd__help"
                ;;
            falltool__subcmd__train__subcmd__localizer,predict)
                cmd="falltool__subcmd__train__subcmd__localizer__subcmd__predict"
                ;;
            falltool__subcmd__train__subcmd__localizer__subcmd__help,help)
                cmd="falltool__subcmd__train__subcmd__localizer__subcmd__help__subcmd__help"
                ;;
            falltool__subcmd__train__subcmd__localizer__subcmd__help,predict)
                cmd="falltool__subcmd__train__subcmd__localizer__subcmd__help__subcmd__predict"
                ;;
            *)
                ;;
        esac
    done

    case "${cmd}" in
        falltool)
            opts="-q -h -V --json --quiet --help --version sisfall-prep fl-sim fl-train-local fl-client bag-to-fingerprint heatmap train-localizer yolo-convert eval-vision pipeline-run combine-reliability help"
            if [[ ${cur} == -* || ${COMP_CWORD} -eq 1 ]] ; then
                COMPREPLY=( $(compgen -W "${opts}" -- "${cur}") )
                return 0
            fi
            case "${prev}" in
                *)
                    COMPREPLY=()
                    ;;
            esac
            COMPREPLY=( $(compgen -W "${opts}" -- "${cur}") )
            return 0
            ;;
        falltool__subcmd__bag__subcmd__to__subcmd__fingerprint)
            opts="-q -h -V --bag --out --poses-csv --odom-topic --tf-topic --map-frame --odom-frame --rssi-topic --rssi-id-field --rssi-value-field --rssi-stamp-field --time --align --dtw-window --dtw-max-cells --tolerance --direction --fill --anchors-from --force --json --quiet --help --version"
            if [[ ${cur} == -* || ${COMP_CWORD} -eq 2 ]] ; then
                COMPREPLY=( $(compgen -W "${opts}" -- "${cur}") )
                return 0
            fi
            case "${prev}" in
                --bag)
                    COMPREPLY=($(compgen -f "${cur}"))
                    return 0
                    ;;
                --out)
                    COMPREPLY=($(compgen -f "${cur}"))
                    return 0
                    ;;
                --poses-csv)
                    COMPREPLY=($(compgen -f "${cur}"))
                    return 0
                    ;;
                --odom-topic)
                    COMPREPLY=($(compgen -f "${cur}"))
                    return 0
                    ;;
                --tf-topic)
                    COMPREPLY=($(compgen -f "${cur}"))
                    return 0
                    ;;
                --map-frame)
                    COMPREPLY=($(compgen -f "${cur}"))
                    return 0
                    ;;
                --odom-frame)
                    COMPREPLY=($(compgen -f "${cur}"))
                    return 0
                    ;;
                --rssi-topic)
                    COMPREPLY=($(compgen -f "${cur}"))
                    return 0
                    ;;
                --rssi-id-field)
                    COMPREPLY=($(compgen -f "${cur}"))
                    return 0
                    ;;
                --rssi-value-field)
                    COMPREPLY=($(compgen -f "${cur}"))
                    return 0
                    ;;
                --rssi-stamp-field)
                    COMPREPLY=($(compgen -f "${cur}"))
                    return 0
                    ;;
                --time)
                    COMPREPLY=($(compgen -W "header log" -- "${cur}"))
                    return 0
                    ;;
                --align)
                    COMPREPLY=($(compgen -W "dtw nearest interp" -- "${cur}"))
                    return 0
                    ;;
                --dtw-window)
                    COMPREPLY=($(compgen -f "${cur}"))
                    return 0
                    ;;
                --dtw-max-cells)
                    COMPREPLY=($(compgen -f "${cur}"))
                    return 0
                    ;;
                --tolerance)
                    COMPREPLY=($(compgen -f "${cur}"))
                    return 0
                    ;;
                --direction)
                    COMPREPLY=($(compgen -W "backward forward nearest" -- "${cur}"))
                    return 0
                    ;;
                --fill)
                    COMPREPLY=($(compgen -f "${cur}"))
                    return 0
                    ;;
                --anchors-from)
                    COMPREPLY=($(compgen -f "${cur}"))
                    return 0
                    ;;
                *)
                    COMPREPLY=()
                    ;;
            esac
            COMPREPLY=( $(compgen -W "${opts}" -- "${cur}") )
            return 0
            ;;
        falltool__subcmd__combine__subcmd__reliability)
            opts="-q -h -V --paper --input --stage --triggers-per-day --windows-per-day --rate-hz --step --window-fp-rate --policy --draws --seed --min-recall --max-false-alarms-per-day --out --force --json --quiet --help --version"
            if [[ ${cur} == -* || ${COMP_CWORD} -eq 2 ]] ; then
                COMPREPLY=( $(compgen -W "${opts}" -- "${cur}") )
                return 0
            fi
            case "${prev}" in
                --input)
                    COMPREPLY=($(compgen -f "${cur}"))
                    return 0
                    ;;
                --stage)
                    COMPREPLY=($(compgen -f "${cur}"))
                    return 0
                    ;;
                --triggers-per-day)
                    COMPREPLY=($(compgen -f "${cur}"))
                    return 0
                    ;;
                --windows-per-day)
                    COMPREPLY=($(compgen -f "${cur}"))
                    return 0
                    ;;
                --rate-hz)
                    COMPREPLY=($(compgen -f "${cur}"))
                    return 0
                    ;;
                --step)
                    COMPREPLY=($(compgen -f "${cur}"))
                    return 0
                    ;;
                --window-fp-rate)
                    COMPREPLY=($(compgen -f "${cur}"))
                    return 0
                    ;;
                --policy)
                    COMPREPLY=($(compgen -f "${cur}"))
                    return 0
                    ;;
                --draws)
                    COMPREPLY=($(compgen -f "${cur}"))
                    return 0
                    ;;
                --seed)
                    COMPREPLY=($(compgen -f "${cur}"))
                    return 0
                    ;;
                --min-recall)
                    COMPREPLY=($(compgen -f "${cur}"))
                    return 0
                    ;;
                --max-false-alarms-per-day)
                    COMPREPLY=($(compgen -f "${cur}"))
                    return 0
                    ;;
                --out)
                    COMPREPLY=($(compgen -f "${cur}"))
                    return 0
                    ;;
                *)
                    COMPREPLY=()
                    ;;
            esac
            COMPREPLY=( $(compgen -W "${opts}" -- "${cur}") )
            return 0
            ;;
        falltool__subcmd__eval__subcmd__vision)
            opts="-q -h -V --model --data --split --out --backend --head --conf --ap-conf --iou --max-det --class-map --names --imgsz --runs --threads --limit --multi-stage --train-split --seed --force --json --quiet --help --version"
            if [[ ${cur} == -* || ${COMP_CWORD} -eq 2 ]] ; then
                COMPREPLY=( $(compgen -W "${opts}" -- "${cur}") )
                return 0
            fi
            case "${prev}" in
                --model)
                    COMPREPLY=($(compgen -f "${cur}"))
                    return 0
                    ;;
                --data)
                    COMPREPLY=($(compgen -f "${cur}"))
                    return 0
                    ;;
                --split)
                    COMPREPLY=($(compgen -f "${cur}"))
                    return 0
                    ;;
                --out)
                    COMPREPLY=($(compgen -f "${cur}"))
                    return 0
                    ;;
                --backend)
                    COMPREPLY=($(compgen -W "auto ort tract" -- "${cur}"))
                    return 0
                    ;;
                --head)
                    COMPREPLY=($(compgen -W "v8 v10 v5 fastestdet" -- "${cur}"))
                    return 0
                    ;;
                --conf)
                    COMPREPLY=($(compgen -f "${cur}"))
                    return 0
                    ;;
                --ap-conf)
                    COMPREPLY=($(compgen -f "${cur}"))
                    return 0
                    ;;
                --iou)
                    COMPREPLY=($(compgen -f "${cur}"))
                    return 0
                    ;;
                --max-det)
                    COMPREPLY=($(compgen -f "${cur}"))
                    return 0
                    ;;
                --class-map)
                    COMPREPLY=($(compgen -f "${cur}"))
                    return 0
                    ;;
                --names)
                    COMPREPLY=($(compgen -f "${cur}"))
                    return 0
                    ;;
                --imgsz)
                    COMPREPLY=($(compgen -f "${cur}"))
                    return 0
                    ;;
                --runs)
                    COMPREPLY=($(compgen -f "${cur}"))
                    return 0
                    ;;
                --threads)
                    COMPREPLY=($(compgen -f "${cur}"))
                    return 0
                    ;;
                --limit)
                    COMPREPLY=($(compgen -f "${cur}"))
                    return 0
                    ;;
                --train-split)
                    COMPREPLY=($(compgen -f "${cur}"))
                    return 0
                    ;;
                --seed)
                    COMPREPLY=($(compgen -f "${cur}"))
                    return 0
                    ;;
                *)
                    COMPREPLY=()
                    ;;
            esac
            COMPREPLY=( $(compgen -W "${opts}" -- "${cur}") )
            return 0
            ;;
        falltool__subcmd__fl__subcmd__client)
            opts="-q -h -V --superlink --insecure --root-certificates --key --data --subject --max-rounds --exit-when-run-finished --heartbeat-interval --max-wait --max-retries --threads --out --force --json --quiet --help --version"
            if [[ ${cur} == -* || ${COMP_CWORD} -eq 2 ]] ; then
                COMPREPLY=( $(compgen -W "${opts}" -- "${cur}") )
                return 0
            fi
            case "${prev}" in
                --superlink)
                    COMPREPLY=($(compgen -f "${cur}"))
                    return 0
                    ;;
                --root-certificates)
                    COMPREPLY=($(compgen -f "${cur}"))
                    return 0
                    ;;
                --key)
                    COMPREPLY=($(compgen -f "${cur}"))
                    return 0
                    ;;
                --data)
                    COMPREPLY=($(compgen -f "${cur}"))
                    return 0
                    ;;
                --subject)
                    COMPREPLY=($(compgen -f "${cur}"))
                    return 0
                    ;;
                --max-rounds)
                    COMPREPLY=($(compgen -f "${cur}"))
                    return 0
                    ;;
                --heartbeat-interval)
                    COMPREPLY=($(compgen -f "${cur}"))
                    return 0
                    ;;
                --max-wait)
                    COMPREPLY=($(compgen -f "${cur}"))
                    return 0
                    ;;
                --max-retries)
                    COMPREPLY=($(compgen -f "${cur}"))
                    return 0
                    ;;
                --threads)
                    COMPREPLY=($(compgen -f "${cur}"))
                    return 0
                    ;;
                --out)
                    COMPREPLY=($(compgen -f "${cur}"))
                    return 0
                    ;;
                *)
                    COMPREPLY=()
                    ;;
            esac
            COMPREPLY=( $(compgen -W "${opts}" -- "${cur}") )
            return 0
            ;;
        falltool__subcmd__fl__subcmd__sim)
            opts="-q -h -V --data --out --mode --preset --l2 --lstm-units --latent-units --classifier-units --autoencoder-windows --rounds --epochs --local-epochs --client-fraction --dropout-rate --proximal-mu --batch-size --learning-rate --classifier-epochs --classifier-batch-size --classifier-learning-rate --seed --threads --validation-subjects --patience --class-weight --standardize-latents --autoencoder --evaluate-model --k --n --threshold --refractory-s --quick --force --json --quiet --help --version"
            if [[ ${cur} == -* || ${COMP_CWORD} -eq 2 ]] ; then
                COMPREPLY=( $(compgen -W "${opts}" -- "${cur}") )
                return 0
            fi
            case "${prev}" in
                --data)
                    COMPREPLY=($(compgen -f "${cur}"))
                    return 0
                    ;;
                --out)
                    COMPREPLY=($(compgen -f "${cur}"))
                    return 0
                    ;;
                --mode)
                    COMPREPLY=($(compgen -W "fl cl" -- "${cur}"))
                    return 0
                    ;;
                --preset)
                    COMPREPLY=($(compgen -W "authors" -- "${cur}"))
                    return 0
                    ;;
                --l2)
                    COMPREPLY=($(compgen -f "${cur}"))
                    return 0
                    ;;
                --lstm-units)
                    COMPREPLY=($(compgen -f "${cur}"))
                    return 0
                    ;;
                --latent-units)
                    COMPREPLY=($(compgen -f "${cur}"))
                    return 0
                    ;;
                --classifier-units)
                    COMPREPLY=($(compgen -f "${cur}"))
                    return 0
                    ;;
                --autoencoder-windows)
                    COMPREPLY=($(compgen -W "adl all" -- "${cur}"))
                    return 0
                    ;;
                --rounds)
                    COMPREPLY=($(compgen -f "${cur}"))
                    return 0
                    ;;
                --epochs)
                    COMPREPLY=($(compgen -f "${cur}"))
                    return 0
                    ;;
                --local-epochs)
                    COMPREPLY=($(compgen -f "${cur}"))
                    return 0
                    ;;
                --client-fraction)
                    COMPREPLY=($(compgen -f "${cur}"))
                    return 0
                    ;;
                --dropout-rate)
                    COMPREPLY=($(compgen -f "${cur}"))
                    return 0
                    ;;
                --proximal-mu)
                    COMPREPLY=($(compgen -f "${cur}"))
                    return 0
                    ;;
                --batch-size)
                    COMPREPLY=($(compgen -f "${cur}"))
                    return 0
                    ;;
                --learning-rate)
                    COMPREPLY=($(compgen -f "${cur}"))
                    return 0
                    ;;
                --classifier-epochs)
                    COMPREPLY=($(compgen -f "${cur}"))
                    return 0
                    ;;
                --classifier-batch-size)
                    COMPREPLY=($(compgen -f "${cur}"))
                    return 0
                    ;;
                --classifier-learning-rate)
                    COMPREPLY=($(compgen -f "${cur}"))
                    return 0
                    ;;
                --seed)
                    COMPREPLY=($(compgen -f "${cur}"))
                    return 0
                    ;;
                --threads)
                    COMPREPLY=($(compgen -f "${cur}"))
                    return 0
                    ;;
                --validation-subjects)
                    COMPREPLY=($(compgen -f "${cur}"))
                    return 0
                    ;;
                --patience)
                    COMPREPLY=($(compgen -f "${cur}"))
                    return 0
                    ;;
                --class-weight)
                    COMPREPLY=($(compgen -W "none balanced" -- "${cur}"))
                    return 0
                    ;;
                --autoencoder)
                    COMPREPLY=($(compgen -f "${cur}"))
                    return 0
                    ;;
                --evaluate-model)
                    COMPREPLY=($(compgen -f "${cur}"))
                    return 0
                    ;;
                --k)
                    COMPREPLY=($(compgen -f "${cur}"))
                    return 0
                    ;;
                --n)
                    COMPREPLY=($(compgen -f "${cur}"))
                    return 0
                    ;;
                --threshold)
                    COMPREPLY=($(compgen -f "${cur}"))
                    return 0
                    ;;
                --refractory-s)
                    COMPREPLY=($(compgen -f "${cur}"))
                    return 0
                    ;;
                *)
                    COMPREPLY=()
                    ;;
            esac
            COMPREPLY=( $(compgen -W "${opts}" -- "${cur}") )
            return 0
            ;;
        falltool__subcmd__fl__subcmd__train__subcmd__local)
            opts="-q -h -V --data --subject --global --round --init --evaluate --out --local-epochs --batch-size --learning-rate --seed --l2 --lstm-units --latent-units --proximal-mu --autoencoder-windows --npy --force --json --quiet --help --version"
            if [[ ${cur} == -* || ${COMP_CWORD} -eq 2 ]] ; then
                COMPREPLY=( $(compgen -W "${opts}" -- "${cur}") )
                return 0
            fi
            case "${prev}" in
                --data)
                    COMPREPLY=($(compgen -f "${cur}"))
                    return 0
                    ;;
                --subject)
                    COMPREPLY=($(compgen -f "${cur}"))
                    return 0
                    ;;
                --global)
                    COMPREPLY=($(compgen -f "${cur}"))
                    return 0
                    ;;
                --round)
                    COMPREPLY=($(compgen -f "${cur}"))
                    return 0
                    ;;
                --out)
                    COMPREPLY=($(compgen -f "${cur}"))
                    return 0
                    ;;
                --local-epochs)
                    COMPREPLY=($(compgen -f "${cur}"))
                    return 0
                    ;;
                --batch-size)
                    COMPREPLY=($(compgen -f "${cur}"))
                    return 0
                    ;;
                --learning-rate)
                    COMPREPLY=($(compgen -f "${cur}"))
                    return 0
                    ;;
                --seed)
                    COMPREPLY=($(compgen -f "${cur}"))
                    return 0
                    ;;
                --l2)
                    COMPREPLY=($(compgen -f "${cur}"))
                    return 0
                    ;;
                --lstm-units)
                    COMPREPLY=($(compgen -f "${cur}"))
                    return 0
                    ;;
                --latent-units)
                    COMPREPLY=($(compgen -f "${cur}"))
                    return 0
                    ;;
                --proximal-mu)
                    COMPREPLY=($(compgen -f "${cur}"))
                    return 0
                    ;;
                --autoencoder-windows)
                    COMPREPLY=($(compgen -W "adl all" -- "${cur}"))
                    return 0
                    ;;
                *)
                    COMPREPLY=()
                    ;;
            esac
            COMPREPLY=( $(compgen -W "${opts}" -- "${cur}") )
            return 0
            ;;
        falltool__subcmd__heatmap)
            opts="-q -h -V --fingerprint --map --out --block --x-col --y-col --rssi-cols --missing-value --range --anchor-positions --full-map --size --force --json --quiet --help --version"
            if [[ ${cur} == -* || ${COMP_CWORD} -eq 2 ]] ; then
                COMPREPLY=( $(compgen -W "${opts}" -- "${cur}") )
                return 0
            fi
            case "${prev}" in
                --fingerprint)
                    COMPREPLY=($(compgen -f "${cur}"))
                    return 0
                    ;;
                --map)
                    COMPREPLY=($(compgen -f "${cur}"))
                    return 0
                    ;;
                --out)
                    COMPREPLY=($(compgen -f "${cur}"))
                    return 0
                    ;;
                --block)
                    COMPREPLY=($(compgen -f "${cur}"))
                    return 0
                    ;;
                --x-col)
                    COMPREPLY=($(compgen -f "${cur}"))
                    return 0
                    ;;
                --y-col)
                    COMPREPLY=($(compgen -f "${cur}"))
                    return 0
                    ;;
                --rssi-cols)
                    COMPREPLY=($(compgen -f "${cur}"))
                    return 0
                    ;;
                --missing-value)
                    COMPREPLY=($(compgen -f "${cur}"))
                    return 0
                    ;;
                --range)
                    COMPREPLY=($(compgen -f "${cur}"))
                    return 0
                    ;;
                --anchor-positions)
                    COMPREPLY=($(compgen -f "${cur}"))
                    return 0
                    ;;
                --size)
                    COMPREPLY=($(compgen -f "${cur}"))
                    return 0
                    ;;
                *)
                    COMPREPLY=()
                    ;;
            esac
            COMPREPLY=( $(compgen -W "${opts}" -- "${cur}") )
            return 0
            ;;
        falltool__subcmd__help)
            opts="sisfall-prep fl-sim fl-train-local fl-client bag-to-fingerprint heatmap train-localizer yolo-convert eval-vision pipeline-run combine-reliability help"
            if [[ ${cur} == -* || ${COMP_CWORD} -eq 2 ]] ; then
                COMPREPLY=( $(compgen -W "${opts}" -- "${cur}") )
                return 0
            fi
            case "${prev}" in
                *)
                    COMPREPLY=()
                    ;;
            esac
            COMPREPLY=( $(compgen -W "${opts}" -- "${cur}") )
            return 0
            ;;
        falltool__subcmd__help__subcmd__bag__subcmd__to__subcmd__fingerprint)
            opts=""
            if [[ ${cur} == -* || ${COMP_CWORD} -eq 3 ]] ; then
                COMPREPLY=( $(compgen -W "${opts}" -- "${cur}") )
                return 0
            fi
            case "${prev}" in
                *)
                    COMPREPLY=()
                    ;;
            esac
            COMPREPLY=( $(compgen -W "${opts}" -- "${cur}") )
            return 0
            ;;
        falltool__subcmd__help__subcmd__combine__subcmd__reliability)
            opts=""
            if [[ ${cur} == -* || ${COMP_CWORD} -eq 3 ]] ; then
                COMPREPLY=( $(compgen -W "${opts}" -- "${cur}") )
                return 0
            fi
            case "${prev}" in
                *)
                    COMPREPLY=()
                    ;;
            esac
            COMPREPLY=( $(compgen -W "${opts}" -- "${cur}") )
            return 0
            ;;
        falltool__subcmd__help__subcmd__eval__subcmd__vision)
            opts=""
            if [[ ${cur} == -* || ${COMP_CWORD} -eq 3 ]] ; then
                COMPREPLY=( $(compgen -W "${opts}" -- "${cur}") )
                return 0
            fi
            case "${prev}" in
                *)
                    COMPREPLY=()
                    ;;
            esac
            COMPREPLY=( $(compgen -W "${opts}" -- "${cur}") )
            return 0
            ;;
        falltool__subcmd__help__subcmd__fl__subcmd__client)
            opts=""
            if [[ ${cur} == -* || ${COMP_CWORD} -eq 3 ]] ; then
                COMPREPLY=( $(compgen -W "${opts}" -- "${cur}") )
                return 0
            fi
            case "${prev}" in
                *)
                    COMPREPLY=()
                    ;;
            esac
            COMPREPLY=( $(compgen -W "${opts}" -- "${cur}") )
            return 0
            ;;
        falltool__subcmd__help__subcmd__fl__subcmd__sim)
            opts=""
            if [[ ${cur} == -* || ${COMP_CWORD} -eq 3 ]] ; then
                COMPREPLY=( $(compgen -W "${opts}" -- "${cur}") )
                return 0
            fi
            case "${prev}" in
                *)
                    COMPREPLY=()
                    ;;
            esac
            COMPREPLY=( $(compgen -W "${opts}" -- "${cur}") )
            return 0
            ;;
        falltool__subcmd__help__subcmd__fl__subcmd__train__subcmd__local)
            opts=""
            if [[ ${cur} == -* || ${COMP_CWORD} -eq 3 ]] ; then
                COMPREPLY=( $(compgen -W "${opts}" -- "${cur}") )
                return 0
            fi
            case "${prev}" in
                *)
                    COMPREPLY=()
                    ;;
            esac
            COMPREPLY=( $(compgen -W "${opts}" -- "${cur}") )
            return 0
            ;;
        falltool__subcmd__help__subcmd__heatmap)
            opts=""
            if [[ ${cur} == -* || ${COMP_CWORD} -eq 3 ]] ; then
                COMPREPLY=( $(compgen -W "${opts}" -- "${cur}") )
                return 0
            fi
            case "${prev}" in
                *)
                    COMPREPLY=()
                    ;;
            esac
            COMPREPLY=( $(compgen -W "${opts}" -- "${cur}") )
            return 0
            ;;
        falltool__subcmd__help__subcmd__help)
            opts=""
            if [[ ${cur} == -* || ${COMP_CWORD} -eq 3 ]] ; then
                COMPREPLY=( $(compgen -W "${opts}" -- "${cur}") )
                return 0
            fi
            case "${prev}" in
                *)
                    COMPREPLY=()
                    ;;
            esac
            COMPREPLY=( $(compgen -W "${opts}" -- "${cur}") )
            return 0
            ;;
        falltool__subcmd__help__subcmd__pipeline__subcmd__run)
            opts=""
            if [[ ${cur} == -* || ${COMP_CWORD} -eq 3 ]] ; then
                COMPREPLY=( $(compgen -W "${opts}" -- "${cur}") )
                return 0
            fi
            case "${prev}" in
                *)
                    COMPREPLY=()
                    ;;
            esac
            COMPREPLY=( $(compgen -W "${opts}" -- "${cur}") )
            return 0
            ;;
        falltool__subcmd__help__subcmd__sisfall__subcmd__prep)
            opts=""
            if [[ ${cur} == -* || ${COMP_CWORD} -eq 3 ]] ; then
                COMPREPLY=( $(compgen -W "${opts}" -- "${cur}") )
                return 0
            fi
            case "${prev}" in
                *)
                    COMPREPLY=()
                    ;;
            esac
            COMPREPLY=( $(compgen -W "${opts}" -- "${cur}") )
            return 0
            ;;
        falltool__subcmd__help__subcmd__train__subcmd__localizer)
            opts="predict"
            if [[ ${cur} == -* || ${COMP_CWORD} -eq 3 ]] ; then
                COMPREPLY=( $(compgen -W "${opts}" -- "${cur}") )
                return 0
            fi
            case "${prev}" in
                *)
                    COMPREPLY=()
                    ;;
            esac
            COMPREPLY=( $(compgen -W "${opts}" -- "${cur}") )
            return 0
            ;;
        falltool__subcmd__help__subcmd__train__subcmd__localizer__subcmd__predict)
            opts=""
            if [[ ${cur} == -* || ${COMP_CWORD} -eq 4 ]] ; then
                COMPREPLY=( $(compgen -W "${opts}" -- "${cur}") )
                return 0
            fi
            case "${prev}" in
                *)
                    COMPREPLY=()
                    ;;
            esac
            COMPREPLY=( $(compgen -W "${opts}" -- "${cur}") )
            return 0
            ;;
        falltool__subcmd__help__subcmd__yolo__subcmd__convert)
            opts=""
            if [[ ${cur} == -* || ${COMP_CWORD} -eq 3 ]] ; then
                COMPREPLY=( $(compgen -W "${opts}" -- "${cur}") )
                return 0
            fi
            case "${prev}" in
                *)
                    COMPREPLY=()
                    ;;
            esac
            COMPREPLY=( $(compgen -W "${opts}" -- "${cur}") )
            return 0
            ;;
        falltool__subcmd__pipeline__subcmd__run)
            opts="-q -h -V --scenario --bag --imu-topic --rssi-topic --rssi-id-field --rssi-value-field --rssi-stamp-field --odom-topic --tf-topic --map-frame --odom-frame --map-topic --map --camera-topic --scenario-topic --robot-start --robot-speed-m-s --robot-timeout-s --packet-s --record --run-storage --no-passthrough --rssi-layout --out --force --detector --localizer --vision-model --backend --shared --stage2-features --stage2-model --stage2-classifier --seed --conf --fallen-classes --person-classes --k --n --threshold --refractory-s --rssi-window-s --inflation-radius-m --allow-unknown --vision-fps --arrival-watch-s --confirm-frames --policy --match-before-s --match-after-s --min-recall --max-false-alarms-per-hour --json --quiet --help --version"
            if [[ ${cur} == -* || ${COMP_CWORD} -eq 2 ]] ; then
                COMPREPLY=( $(compgen -W "${opts}" -- "${cur}") )
                return 0
            fi
            case "${prev}" in
                --scenario)
                    COMPREPLY=($(compgen -f "${cur}"))
                    return 0
                    ;;
                --bag)
                    COMPREPLY=($(compgen -f "${cur}"))
                    return 0
                    ;;
                --imu-topic)
                    COMPREPLY=($(compgen -f "${cur}"))
                    return 0
                    ;;
                --rssi-topic)
                    COMPREPLY=($(compgen -f "${cur}"))
                    return 0
                    ;;
                --rssi-id-field)
                    COMPREPLY=($(compgen -f "${cur}"))
                    return 0
                    ;;
                --rssi-value-field)
                    COMPREPLY=($(compgen -f "${cur}"))
                    return 0
                    ;;
                --rssi-stamp-field)
                    COMPREPLY=($(compgen -f "${cur}"))
                    return 0
                    ;;
                --odom-topic)
                    COMPREPLY=($(compgen -f "${cur}"))
                    return 0
                    ;;
                --tf-topic)
                    COMPREPLY=($(compgen -f "${cur}"))
                    return 0
                    ;;
                --map-frame)
                    COMPREPLY=($(compgen -f "${cur}"))
                    return 0
                    ;;
                --odom-frame)
                    COMPREPLY=($(compgen -f "${cur}"))
                    return 0
                    ;;
                --map-topic)
                    COMPREPLY=($(compgen -f "${cur}"))
                    return 0
                    ;;
                --map)
                    COMPREPLY=($(compgen -f "${cur}"))
                    return 0
                    ;;
                --camera-topic)
                    COMPREPLY=($(compgen -f "${cur}"))
                    return 0
                    ;;
                --scenario-topic)
                    COMPREPLY=($(compgen -f "${cur}"))
                    return 0
                    ;;
                --robot-start)
                    COMPREPLY=($(compgen -f "${cur}"))
                    return 0
                    ;;
                --robot-speed-m-s)
                    COMPREPLY=($(compgen -f "${cur}"))
                    return 0
                    ;;
                --robot-timeout-s)
                    COMPREPLY=($(compgen -f "${cur}"))
                    return 0
                    ;;
                --packet-s)
                    COMPREPLY=($(compgen -f "${cur}"))
                    return 0
                    ;;
                --record)
                    COMPREPLY=($(compgen -W "mcap sqlite3" -- "${cur}"))
                    return 0
                    ;;
                --run-storage)
                    COMPREPLY=($(compgen -W "mcap sqlite3" -- "${cur}"))
                    return 0
                    ;;
                --rssi-layout)
                    COMPREPLY=($(compgen -W "ble-scan json-string" -- "${cur}"))
                    return 0
                    ;;
                --out)
                    COMPREPLY=($(compgen -f "${cur}"))
                    return 0
                    ;;
                --detector)
                    COMPREPLY=($(compgen -f "${cur}"))
                    return 0
                    ;;
                --localizer)
                    COMPREPLY=($(compgen -f "${cur}"))
                    return 0
                    ;;
                --vision-model)
                    COMPREPLY=($(compgen -f "${cur}"))
                    return 0
                    ;;
                --backend)
                    COMPREPLY=($(compgen -W "auto ort tract" -- "${cur}"))
                    return 0
                    ;;
                --shared)
                    COMPREPLY=($(compgen -f "${cur}"))
                    return 0
                    ;;
                --stage2-features)
                    COMPREPLY=($(compgen -f "${cur}"))
                    return 0
                    ;;
                --stage2-model)
                    COMPREPLY=($(compgen -f "${cur}"))
                    return 0
                    ;;
                --stage2-classifier)
                    COMPREPLY=($(compgen -W "random-forest logistic-regression gradient-boosting svm" -- "${cur}"))
                    return 0
                    ;;
                --seed)
                    COMPREPLY=($(compgen -f "${cur}"))
                    return 0
                    ;;
                --conf)
                    COMPREPLY=($(compgen -f "${cur}"))
                    return 0
                    ;;
                --fallen-classes)
                    COMPREPLY=($(compgen -f "${cur}"))
                    return 0
                    ;;
                --person-classes)
                    COMPREPLY=($(compgen -f "${cur}"))
                    return 0
                    ;;
                --k)
                    COMPREPLY=($(compgen -f "${cur}"))
                    return 0
                    ;;
                --n)
                    COMPREPLY=($(compgen -f "${cur}"))
                    return 0
                    ;;
                --threshold)
                    COMPREPLY=($(compgen -f "${cur}"))
                    return 0
                    ;;
                --refractory-s)
                    COMPREPLY=($(compgen -f "${cur}"))
                    return 0
                    ;;
                --rssi-window-s)
                    COMPREPLY=($(compgen -f "${cur}"))
                    return 0
                    ;;
                --inflation-radius-m)
                    COMPREPLY=($(compgen -f "${cur}"))
                    return 0
                    ;;
                --vision-fps)
                    COMPREPLY=($(compgen -f "${cur}"))
                    return 0
                    ;;
                --arrival-watch-s)
                    COMPREPLY=($(compgen -f "${cur}"))
                    return 0
                    ;;
                --confirm-frames)
                    COMPREPLY=($(compgen -f "${cur}"))
                    return 0
                    ;;
                --policy)
                    COMPREPLY=($(compgen -f "${cur}"))
                    return 0
                    ;;
                --match-before-s)
                    COMPREPLY=($(compgen -f "${cur}"))
                    return 0
                    ;;
                --match-after-s)
                    COMPREPLY=($(compgen -f "${cur}"))
                    return 0
                    ;;
                --min-recall)
                    COMPREPLY=($(compgen -f "${cur}"))
                    return 0
                    ;;
                --max-false-alarms-per-hour)
                    COMPREPLY=($(compgen -f "${cur}"))
                    return 0
                    ;;
                *)
                    COMPREPLY=()
                    ;;
            esac
            COMPREPLY=( $(compgen -W "${opts}" -- "${cur}") )
            return 0
            ;;
        falltool__subcmd__sisfall__subcmd__prep)
            opts="-q -h -V --input --out --force --preset --accel --rate --resample --smooth --ewm-span --ewm-alpha --ewm-adjust --savgol-window --savgol-order --window --step --fall-windows --momentum-threshold --split --scaler-fit --labeled-fraction --test-fraction --seed --no-scale --skip-bad --json --quiet --help --version"
            if [[ ${cur} == -* || ${COMP_CWORD} -eq 2 ]] ; then
                COMPREPLY=( $(compgen -W "${opts}" -- "${cur}") )
                return 0
            fi
            case "${prev}" in
                --input)
                    COMPREPLY=($(compgen -f "${cur}"))
                    return 0
                    ;;
                --out)
                    COMPREPLY=($(compgen -f "${cur}"))
                    return 0
                    ;;
                --preset)
                    COMPREPLY=($(compgen -W "paper authors authors-exact" -- "${cur}"))
                    return 0
                    ;;
                --accel)
                    COMPREPLY=($(compgen -W "adxl345 mma8451q" -- "${cur}"))
                    return 0
                    ;;
                --rate)
                    COMPREPLY=($(compgen -f "${cur}"))
                    return 0
                    ;;
                --resample)
                    COMPREPLY=($(compgen -W "linear poly linear-int16" -- "${cur}"))
                    return 0
                    ;;
                --smooth)
                    COMPREPLY=($(compgen -W "ewm savgol none" -- "${cur}"))
                    return 0
                    ;;
                --ewm-span)
                    COMPREPLY=($(compgen -f "${cur}"))
                    return 0
                    ;;
                --ewm-alpha)
                    COMPREPLY=($(compgen -f "${cur}"))
                    return 0
                    ;;
                --ewm-adjust)
                    COMPREPLY=($(compgen -W "true false" -- "${cur}"))
                    return 0
                    ;;
                --savgol-window)
                    COMPREPLY=($(compgen -f "${cur}"))
                    return 0
                    ;;
                --savgol-order)
                    COMPREPLY=($(compgen -f "${cur}"))
                    return 0
                    ;;
                --window)
                    COMPREPLY=($(compgen -f "${cur}"))
                    return 0
                    ;;
                --step)
                    COMPREPLY=($(compgen -f "${cur}"))
                    return 0
                    ;;
                --fall-windows)
                    COMPREPLY=($(compgen -W "all momentum momentum-both" -- "${cur}"))
                    return 0
                    ;;
                --momentum-threshold)
                    COMPREPLY=($(compgen -f "${cur}"))
                    return 0
                    ;;
                --split)
                    COMPREPLY=($(compgen -W "subjects windows authors" -- "${cur}"))
                    return 0
                    ;;
                --scaler-fit)
                    COMPREPLY=($(compgen -W "training d" -- "${cur}"))
                    return 0
                    ;;
                --labeled-fraction)
                    COMPREPLY=($(compgen -f "${cur}"))
                    return 0
                    ;;
                --test-fraction)
                    COMPREPLY=($(compgen -f "${cur}"))
                    return 0
                    ;;
                --seed)
                    COMPREPLY=($(compgen -f "${cur}"))
                    return 0
                    ;;
                *)
                    COMPREPLY=()
                    ;;
            esac
            COMPREPLY=( $(compgen -W "${opts}" -- "${cur}") )
            return 0
            ;;
        falltool__subcmd__train__subcmd__localizer)
            opts="-q -h -V --fingerprint --out --force --predict --model --x-col --y-col --rssi-cols --missing-value --group-col --group-gap --time-col --time-unit --missing-rssi --models --features --test-fraction --seed --select --threads --svr-c --svr-epsilon --svr-gamma --rf-trees --rf-max-features --max-depth --min-samples-leaf --mlp-hidden --mlp-alpha --mlp-learning-rate --mlp-epochs --mlp-batch --gb-trees --gb-learning-rate --gb-max-depth --gb-subsample --gp-fit-subset --gp-max-train --json --quiet --help --version predict help"
            if [[ ${cur} == -* || ${COMP_CWORD} -eq 2 ]] ; then
                COMPREPLY=( $(compgen -W "${opts}" -- "${cur}") )
                return 0
            fi
            case "${prev}" in
                --fingerprint)
                    COMPREPLY=($(compgen -f "${cur}"))
                    return 0
                    ;;
                --out)
                    COMPREPLY=($(compgen -f "${cur}"))
                    return 0
                    ;;
                --predict)
                    COMPREPLY=($(compgen -f "${cur}"))
                    return 0
                    ;;
                --model)
                    COMPREPLY=($(compgen -f "${cur}"))
                    return 0
                    ;;
                --x-col)
                    COMPREPLY=($(compgen -f "${cur}"))
                    return 0
                    ;;
                --y-col)
                    COMPREPLY=($(compgen -f "${cur}"))
                    return 0
                    ;;
                --rssi-cols)
                    COMPREPLY=($(compgen -f "${cur}"))
                    return 0
                    ;;
                --missing-value)
                    COMPREPLY=($(compgen -f "${cur}"))
                    return 0
                    ;;
                --group-col)
                    COMPREPLY=($(compgen -f "${cur}"))
                    return 0
                    ;;
                --group-gap)
                    COMPREPLY=($(compgen -f "${cur}"))
                    return 0
                    ;;
                --time-col)
                    COMPREPLY=($(compgen -f "${cur}"))
                    return 0
                    ;;
                --time-unit)
                    COMPREPLY=($(compgen -W "s ms us ns" -- "${cur}"))
                    return 0
                    ;;
                --missing-rssi)
                    COMPREPLY=($(compgen -f "${cur}"))
                    return 0
                    ;;
                --models)
                    COMPREPLY=($(compgen -f "${cur}"))
                    return 0
                    ;;
                --features)
                    COMPREPLY=($(compgen -f "${cur}"))
                    return 0
                    ;;
                --test-fraction)
                    COMPREPLY=($(compgen -f "${cur}"))
                    return 0
                    ;;
                --seed)
                    COMPREPLY=($(compgen -f "${cur}"))
                    return 0
                    ;;
                --select)
                    COMPREPLY=($(compgen -f "${cur}"))
                    return 0
                    ;;
                --threads)
                    COMPREPLY=($(compgen -f "${cur}"))
                    return 0
                    ;;
                --svr-c)
                    COMPREPLY=($(compgen -f "${cur}"))
                    return 0
                    ;;
                --svr-epsilon)
                    COMPREPLY=($(compgen -f "${cur}"))
                    return 0
                    ;;
                --svr-gamma)
                    COMPREPLY=($(compgen -f "${cur}"))
                    return 0
                    ;;
                --rf-trees)
                    COMPREPLY=($(compgen -f "${cur}"))
                    return 0
                    ;;
                --rf-max-features)
                    COMPREPLY=($(compgen -f "${cur}"))
                    return 0
                    ;;
                --max-depth)
                    COMPREPLY=($(compgen -f "${cur}"))
                    return 0
                    ;;
                --min-samples-leaf)
                    COMPREPLY=($(compgen -f "${cur}"))
                    return 0
                    ;;
                --mlp-hidden)
                    COMPREPLY=($(compgen -f "${cur}"))
                    return 0
                    ;;
                --mlp-alpha)
                    COMPREPLY=($(compgen -f "${cur}"))
                    return 0
                    ;;
                --mlp-learning-rate)
                    COMPREPLY=($(compgen -f "${cur}"))
                    return 0
                    ;;
                --mlp-epochs)
                    COMPREPLY=($(compgen -f "${cur}"))
                    return 0
                    ;;
                --mlp-batch)
                    COMPREPLY=($(compgen -f "${cur}"))
                    return 0
                    ;;
                --gb-trees)
                    COMPREPLY=($(compgen -f "${cur}"))
                    return 0
                    ;;
                --gb-learning-rate)
                    COMPREPLY=($(compgen -f "${cur}"))
                    return 0
                    ;;
                --gb-max-depth)
                    COMPREPLY=($(compgen -f "${cur}"))
                    return 0
                    ;;
                --gb-subsample)
                    COMPREPLY=($(compgen -f "${cur}"))
                    return 0
                    ;;
                --gp-fit-subset)
                    COMPREPLY=($(compgen -f "${cur}"))
                    return 0
                    ;;
                --gp-max-train)
                    COMPREPLY=($(compgen -f "${cur}"))
                    return 0
                    ;;
                *)
                    COMPREPLY=()
                    ;;
            esac
            COMPREPLY=( $(compgen -W "${opts}" -- "${cur}") )
            return 0
            ;;
        falltool__subcmd__train__subcmd__localizer__subcmd__help)
            opts="predict help"
            if [[ ${cur} == -* || ${COMP_CWORD} -eq 3 ]] ; then
                COMPREPLY=( $(compgen -W "${opts}" -- "${cur}") )
                return 0
            fi
            case "${prev}" in
                *)
                    COMPREPLY=()
                    ;;
            esac
            COMPREPLY=( $(compgen -W "${opts}" -- "${cur}") )
            return 0
            ;;
        falltool__subcmd__train__subcmd__localizer__subcmd__help__subcmd__help)
            opts=""
            if [[ ${cur} == -* || ${COMP_CWORD} -eq 4 ]] ; then
                COMPREPLY=( $(compgen -W "${opts}" -- "${cur}") )
                return 0
            fi
            case "${prev}" in
                *)
                    COMPREPLY=()
                    ;;
            esac
            COMPREPLY=( $(compgen -W "${opts}" -- "${cur}") )
            return 0
            ;;
        falltool__subcmd__train__subcmd__localizer__subcmd__help__subcmd__predict)
            opts=""
            if [[ ${cur} == -* || ${COMP_CWORD} -eq 4 ]] ; then
                COMPREPLY=( $(compgen -W "${opts}" -- "${cur}") )
                return 0
            fi
            case "${prev}" in
                *)
                    COMPREPLY=()
                    ;;
            esac
            COMPREPLY=( $(compgen -W "${opts}" -- "${cur}") )
            return 0
            ;;
        falltool__subcmd__train__subcmd__localizer__subcmd__predict)
            opts="-q -h -V --model --input --out --force --x-col --y-col --rssi-cols --missing-value --json --quiet --help --version"
            if [[ ${cur} == -* || ${COMP_CWORD} -eq 3 ]] ; then
                COMPREPLY=( $(compgen -W "${opts}" -- "${cur}") )
                return 0
            fi
            case "${prev}" in
                --model)
                    COMPREPLY=($(compgen -f "${cur}"))
                    return 0
                    ;;
                --input)
                    COMPREPLY=($(compgen -f "${cur}"))
                    return 0
                    ;;
                --out)
                    COMPREPLY=($(compgen -f "${cur}"))
                    return 0
                    ;;
                --x-col)
                    COMPREPLY=($(compgen -f "${cur}"))
                    return 0
                    ;;
                --y-col)
                    COMPREPLY=($(compgen -f "${cur}"))
                    return 0
                    ;;
                --rssi-cols)
                    COMPREPLY=($(compgen -f "${cur}"))
                    return 0
                    ;;
                --missing-value)
                    COMPREPLY=($(compgen -f "${cur}"))
                    return 0
                    ;;
                *)
                    COMPREPLY=()
                    ;;
            esac
            COMPREPLY=( $(compgen -W "${opts}" -- "${cur}") )
            return 0
            ;;
        falltool__subcmd__yolo__subcmd__convert)
            opts="-q -h -V --input --out --imgsz --resize --train --val --test --strict --force --json --quiet --help --version"
            if [[ ${cur} == -* || ${COMP_CWORD} -eq 2 ]] ; then
                COMPREPLY=( $(compgen -W "${opts}" -- "${cur}") )
                return 0
            fi
            case "${prev}" in
                --input)
                    COMPREPLY=($(compgen -f "${cur}"))
                    return 0
                    ;;
                --out)
                    COMPREPLY=($(compgen -f "${cur}"))
                    return 0
                    ;;
                --imgsz)
                    COMPREPLY=($(compgen -f "${cur}"))
                    return 0
                    ;;
                --resize)
                    COMPREPLY=($(compgen -W "letterbox fit stretch" -- "${cur}"))
                    return 0
                    ;;
                --train)
                    COMPREPLY=($(compgen -f "${cur}"))
                    return 0
                    ;;
                --val)
                    COMPREPLY=($(compgen -f "${cur}"))
                    return 0
                    ;;
                --test)
                    COMPREPLY=($(compgen -f "${cur}"))
                    return 0
                    ;;
                *)
                    COMPREPLY=()
                    ;;
            esac
            COMPREPLY=( $(compgen -W "${opts}" -- "${cur}") )
            return 0
            ;;
    esac
}

if [[ "${BASH_VERSINFO[0]}" -eq 4 && "${BASH_VERSINFO[1]}" -ge 4 || "${BASH_VERSINFO[0]}" -gt 4 ]]; then
    complete -F _falltool -o nosort -o bashdefault -o default falltool
else
    complete -F _falltool -o bashdefault -o default falltool
fi
