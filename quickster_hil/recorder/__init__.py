"""The recorder: turns the LCM bus (live, or an lcm-logger log) into a Rerun recording (DESIGN §7).

    core.Converter   pure conversion: (channel, raw bytes, receive time) events -> Rerun calls
    receiver         child process that only stores raw bytes from the socket (never loses)
    cli              `quickster-hil recorder`: the live process
    rebuild          `quickster-hil record --from LOG.lcm`: the same recording offline
    log_analysis     pure functions over a log (counts, speeds, timing) used by `inspect`
    paths            every entity path, in one place
"""
