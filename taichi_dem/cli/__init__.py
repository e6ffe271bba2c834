"""The ``taichi-dem`` command: one entry point with a subcommand per app.

``main.py`` builds the parser and dispatches; each subcommand is a module with ``HELP`` (one
line), ``configure(parser)`` (its own arguments) and ``main(args) -> int`` (the exit code),
imported only when that subcommand runs. ``runlog.py`` is the console and ``run.log`` logging.
The exit codes below are the same for every subcommand (docs/ARCHITECTURE.md, "The command").

Importing this package imports neither Taichi nor NumPy.
"""

EXIT_OK = 0
EXIT_INTERNAL = 1
EXIT_INPUT = 2
EXIT_RUN = 3
EXIT_SYSTEM = 4
EXIT_UNAVAILABLE = 5
EXIT_SIGNAL = {"SIGINT": 130, "SIGTERM": 143}  # 128 + signal number, as a shell reports it

# (code, meaning): the table in `taichi-dem --help` and README.md.
EXIT_CODES = (
    (EXIT_OK, "done (deposit: also settled early by --settle-ke)"),
    (EXIT_INTERNAL, "internal error, a bug: the traceback is in run.log (and on the console "
                    "with -v)"),
    (EXIT_INPUT, "bad input: an option, scene file or input file, or an input file or "
                 "folder that is not there (the message names the value, why, and the fix); "
                 "also argparse's usage errors, and out of memory"),
    (EXIT_RUN, "a run failed: a run-time guard stopped a simulation (NaN, an escaped disk, "
               "too much overlap, too few contact slots), or a bench run FAILED"),
    (EXIT_SYSTEM, "the system refused: a file that is there could not be read, or one "
                  "could not be written, or no display for a window"),
    (EXIT_UNAVAILABLE, "the subcommand is not available in this build"),
    (EXIT_SIGNAL["SIGINT"], "interrupted by SIGINT (Ctrl-C); deposit first writes a "
                            "checkpoint and its outputs: --resume continues"),
    (EXIT_SIGNAL["SIGTERM"], "stopped by SIGTERM, as for SIGINT"),
)
