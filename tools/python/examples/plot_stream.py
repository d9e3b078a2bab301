#!/usr/bin/env python3
"""Plots the fingers' contact forces of a running pipeline live (`plant/state`), or prints
them when matplotlib is not installed (or with `--print`).

    dexpipe run &                                  # the default pipeline, prefix dexpipe_
    python3 tools/python/examples/plot_stream.py   # --prefix P for another run

It joins the run as one more subscriber (the Rust processes do not notice it) and reads each
state in place from shared memory; only the plotted numbers are copied, into a ring buffer.
"""

import argparse
import collections
import os

import dexpipe

try:
    import matplotlib.pyplot as plt
except ImportError:  # matplotlib is optional
    plt = None

WINDOW = 2000  # states shown, the last 2 s at 1 kHz


def main():
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--prefix", default=dexpipe.prefix_from_env())
    parser.add_argument("--print", action="store_true", help="print instead of plotting")
    args = parser.parse_args()
    plotting = plt is not None and not args.print
    times = collections.deque(maxlen=WINDOW)
    forces = collections.deque(maxlen=WINDOW)
    with dexpipe.Transport(f"py-plot-{os.getpid()}", args.prefix) as transport:
        states = transport.subscribe("plant/state")
        waiter = transport.waiter()
        waiter.attach(states)
        if plotting:
            plt.ion()
            figure, axes = plt.subplots()
            axes.set_xlabel("simulated time, s")
            axes.set_ylabel("contact force, N")
        printed = 0
        while waiter.wait(0.05) is not None:
            while (state := states.receive()) is not None:
                times.append(state.sim_time_ns / 1e9)
                forces.append([f.force_n for f in state.fingers[:state.num_fingers]])
                state.sample.delete()
            if not forces:
                continue
            if plotting:
                if not plt.fignum_exists(figure.number):
                    break
                axes.clear()
                axes.plot(list(times), [list(f) for f in forces])
                axes.set_xlabel("simulated time, s")
                axes.set_ylabel("contact force, N")
                plt.pause(0.001)
            elif len(times) and times[-1] - printed >= 0.1:
                printed = times[-1]
                print(f"t {times[-1]:8.3f} s  force_n " +
                      " ".join(f"{f:7.3f}" for f in forces[-1]), flush=True)
        waiter.close()


if __name__ == "__main__":
    main()
