"""The commands of ``grasp-planner`` that :mod:`planner.cli` parses and runs, one module per
group of commands. A command is a function of the parsed arguments (an ``argparse.Namespace``)
that prints its output and returns its exit status (``None``: 0); it imports what it runs
when it runs, so that every command starts without the others' dependencies. Beside its
commands a module builds their parsers, every flag and its help: its ``add_parser``
(``library``: ``add_meshes_parser`` and ``add_tasks_parser``, since ``hands`` comes between
them), which :func:`planner.cli.build_parser` calls in turn.

- :mod:`planner.commands.common`: what every command shares: :class:`UsageError`, reading a
  JSON input, printing a JSON output, the flags of the option table.
- :mod:`planner.commands.planning`: ``plan`` (and its summary in words) and ``batch``.
- :mod:`planner.commands.grasps`: ``evaluate``, ``verify`` and ``export``, on one grasp.
- :mod:`planner.commands.hands`: ``hands`` (list, show, fetch, import, fk, export).
- :mod:`planner.commands.library`: ``meshes`` and ``tasks``.
- :mod:`planner.commands.paper`: ``reproduce`` and ``simulate``, the paper's results.
"""
