"""The LightningCLI behind ``flatplay train`` (:mod:`train.cli` parses nothing itself and imports
this module only when a subcommand runs, so that ``flatplay train --help`` needs no torch).

flatplay's defaults on top of Lightning's: CSV logs under ``runs/train``, the last checkpoint kept
(a link to the latest checkpoint when nothing is monitored, so one file is written), checkpoint
files written atomically, a ``--threads`` option that ``--trainer.deterministic true`` fixes to 1,
and the run directory / checkpoint path printed at the start / end of ``fit``.
"""

from __future__ import annotations

import logging
import logging.handlers
import os
import warnings
from pathlib import Path
from typing import Optional

from lightning.pytorch.cli import LightningCLI

# Lightning's own subcommands (train.cli keeps a copy for its light --help path; it imports this
# module, never the other way round)
SUBCOMMANDS = tuple(LightningCLI.subcommands())

# torch's intra-op thread count under trainer.deterministic when --threads is not given: CPU
# reductions (convolution backward, matmul) split their sums by thread, so the trained weights
# depend on the thread count; one thread makes them the same on every machine of a kind.
DETERMINISTIC_THREADS = 1


class StartupOutput:
    """Lightning's start-up messages (the seed it set, warnings) held back until the arguments, the
    checkpoint and the data are known to be good (:meth:`release`, called before the Trainer is
    made): a user mistake found before that is the only line printed; otherwise the same lines
    appear in the same order. Only the handlers Lightning put on its own loggers are held."""

    LOGGERS = ("lightning", "lightning.pytorch", "lightning.fabric")

    def __init__(self) -> None:
        self._held: list[tuple[logging.Logger, logging.Handler, logging.handlers.MemoryHandler]] = []
        self._catch: warnings.catch_warnings | None = None
        self._warned: list[warnings.WarningMessage] = []

    def __enter__(self) -> "StartupOutput":
        for name in self.LOGGERS:
            logger = logging.getLogger(name)
            for handler in list(logger.handlers):
                memory = logging.handlers.MemoryHandler(10 ** 6, flushLevel=logging.CRITICAL + 1, target=handler,
                                                        flushOnClose=False)
                logger.removeHandler(handler)
                logger.addHandler(memory)
                self._held.append((logger, handler, memory))
        self._catch = warnings.catch_warnings(record=True)
        self._warned = self._catch.__enter__()
        return self

    def release(self, show: bool = True) -> None:
        """Print what was held (``show``: the warnings, then the log lines) and let Lightning print
        directly again; idempotent."""
        if self._catch is not None:
            self._catch.__exit__(None, None, None)
            self._catch = None
            for w in self._warned if show else []:
                warnings.showwarning(w.message, w.category, w.filename, w.lineno)
        for logger, handler, memory in self._held:
            if show:
                memory.flush()
            logger.removeHandler(memory)
            logger.addHandler(handler)
        self._held = []

    def __exit__(self, kind, value, traceback) -> None:
        from jsonargparse import ArgumentError

        from flatplay.errors import FlatplayError

        self.release(show=not isinstance(value, (FlatplayError, ArgumentError)))


def _fit_only_save_config():
    """Lightning's SaveConfigCallback for ``fit`` alone: a training run directory keeps its
    config.yaml, but ``flatplay train validate`` (often with ``--trainer.logger false``, whose log
    directory is the current one) leaves no stray config.yaml behind."""
    from lightning.pytorch.cli import SaveConfigCallback

    class FitOnlySaveConfig(SaveConfigCallback):
        def setup(self, trainer, pl_module, stage: str) -> None:
            if stage == "fit":
                super().setup(trainer, pl_module, stage)

    return FitOnlySaveConfig


class TrainCLI(LightningCLI):
    """LightningCLI with flatplay's defaults (see the module docstring)."""

    def __init__(self, *args, startup: StartupOutput | None = None, **kwargs) -> None:
        self.startup = startup  # released once the data are known to be good (instantiate_trainer)
        super().__init__(*args, **kwargs)

    def add_arguments_to_parser(self, parser) -> None:
        from lightning.pytorch.callbacks import ModelCheckpoint

        parser.add_lightning_class_args(ModelCheckpoint, "checkpoint")
        parser.set_defaults({"checkpoint.save_last": True})
        parser.add_argument("--threads", type=Optional[int], default=None,
                            help="CPU threads for torch (torch.set_num_threads); default: torch's own, or "
                                 f"{DETERMINISTIC_THREADS} with --trainer.deterministic true")

    def parse_arguments(self, parser, args) -> None:
        """Parse, then check ``--ckpt_path`` before anything reads it (Lightning's hyperparameter
        look-up, the restore in ``fit``): a bad file is one line and nothing is written."""
        super().parse_arguments(parser, args)
        from train.checkpoint_io import SPECIAL_CKPT_PATHS, read_training_checkpoint

        subcommand = self.config.get("subcommand")
        path = self.config[subcommand].get("ckpt_path") if subcommand else None
        self._checked_ckpt = None
        if path is not None and str(path) not in SPECIAL_CKPT_PATHS:
            self._checked_ckpt = (str(path), read_training_checkpoint(path, subcommand))

    def before_instantiate_classes(self) -> None:
        """Pin torch's thread count (``--threads``; 1 under ``trainer.deterministic``) and keep one
        checkpoint file when last == latest (no monitor: ``save_last="link"``)."""
        import torch

        from flatplay import short
        from flatplay.errors import ConfigError

        config = self.config[self.subcommand] if self.subcommand else self.config
        short.apply("train", config)  # FLATPLAY_SHORT=1: the documented-commands test (flatplay.short)
        threads = config.get("threads")
        if threads is None and config.trainer.get("deterministic") not in (None, False):
            threads = DETERMINISTIC_THREADS
        if threads is not None:
            if threads < 1:
                raise ConfigError(f"threads must be >= 1, got {threads}")
            torch.set_num_threads(int(threads))
        ckpt = config.get("checkpoint")
        if ckpt is not None and ckpt.get("monitor") is None and ckpt.get("save_last") is True:
            # with no monitor the kept top-k checkpoint is always the latest one, the same content
            # as last.ckpt: last.ckpt becomes a link to it instead of a second copy
            ckpt.save_last = "link"

    def instantiate_classes(self) -> None:
        """Report a user mistake in a model/data argument as one line (jsonargparse wraps it)."""
        from flatplay.errors import FlatplayError

        try:
            super().instantiate_classes()
        except (FlatplayError, ValueError, TypeError) as e:  # jsonargparse wraps errors in ValueError
            cause: BaseException | None = e
            while cause is not None and not isinstance(cause, FlatplayError):
                cause = cause.__cause__ or cause.__context__
            if cause is None:
                raise
            raise cause from None

    def instantiate_trainer(self, **kwargs):
        from lightning.pytorch.plugins.io import TorchCheckpointIO

        from train.checkpoint_io import AtomicCheckpointIO

        if self.subcommand == "fit" and self.datamodule is not None:
            # the DataModules' setup is idempotent: a data mistake (labels outside the classes, a
            # damaged file) is one line before the Trainer, the run directory or config.yaml exist
            self.datamodule.setup("fit")
        if self.startup is not None:
            self.startup.release()
        trainer = super().instantiate_trainer(**kwargs)
        if type(trainer.strategy.checkpoint_io) is TorchCheckpointIO:  # the user chose none of their own
            trainer.strategy.checkpoint_io = AtomicCheckpointIO()
        if getattr(self, "_checked_ckpt", None) and isinstance(trainer.strategy.checkpoint_io, AtomicCheckpointIO):
            trainer.strategy.checkpoint_io.preload(*self._checked_ckpt)  # read once, checked in parse_arguments
        return trainer

    def before_fit(self) -> None:
        if self.trainer.is_global_zero:
            from flatplay.atomic import check_output_folder, check_unlocked

            for folder, what in output_folders(self.trainer):  # refused before the run is announced
                check_output_folder(folder, what)
                check_unlocked(folder, LOCK_HINT)
        if self.trainer.is_global_zero:
            import torch

            print(f"flatplay train: run directory {_shown(self.trainer.log_dir)} "
                  f"(torch threads: {torch.get_num_threads()})", flush=True)

    def fit(self, model, **kwargs) -> None:
        """``trainer.fit``; when it stops on a user mistake (a FlatplayError from a hook, e.g. a
        ``--ckpt_path`` whose weights do not fit) before anything was trained, the run directory it
        had just made (holding only Lightning's start-up files) is removed again: nothing is left.

        The output folders (:func:`output_folders`) are locked for the whole fit
        (:func:`flatplay.atomic.folder_lock`): a second ``flatplay train`` writing there gets one line;
        temp files of an interrupted checkpoint write are removed under the lock (also those an
        earlier, interrupted run left in its own ``version_N/checkpoints``)."""
        from contextlib import ExitStack

        from flatplay.atomic import folder_lock, remove_temps
        from flatplay.errors import FlatplayError

        zero = self.trainer.is_global_zero
        fresh = _missing_dirs(self.trainer.log_dir) if zero else []
        folders = [folder for folder, _ in output_folders(self.trainer)] if zero else []
        fresh_roots = [Path(f).absolute() for f in folders if not Path(f).exists()]
        with ExitStack() as locks:
            for folder in folders:
                locks.enter_context(folder_lock(folder, LOCK_HINT))
                # what an interrupted checkpoint write left (.epoch=E-step=S.ckpt.tmp-*.ckpt: unloadable), in
                # the folder, its checkpoints/ and every earlier run's version_N/checkpoints/ under it
                for place in (Path(folder), Path(folder) / "checkpoints", *Path(folder).glob("*/checkpoints")):
                    remove_temps(place)
            try:
                self.trainer.fit(model, **kwargs)
            except FlatplayError:
                _remove_fresh(fresh, fresh_roots)
                raise

    def after_fit(self) -> None:
        callback = self.trainer.checkpoint_callback
        if not self.trainer.is_global_zero or callback is None:
            return
        last, best = callback.last_model_path, callback.best_model_path
        if last:
            target = f" -> {Path(os.readlink(last)).name}" if os.path.islink(last) else ""
            print(f"flatplay train: checkpoint {_shown(last)}{target}", flush=True)
        if best and (not last or os.path.realpath(best) != os.path.realpath(last)):
            print(f"flatplay train: best checkpoint {_shown(best)}", flush=True)


# what Lightning writes into a run directory before the first training step
STARTUP_FILES = ("config.yaml", "hparams.yaml", "metrics.csv")
LOCK_HINT = "; wait for it to end or choose another output folder"


def output_folders(trainer) -> list[tuple[str, str]]:
    """``(folder, option)`` pairs a fit writes into: the logger's root (``save_dir/name``, which holds
    the ``version_N`` run directories; ``default_root_dir`` without a logger) and an explicit
    ``--checkpoint.dirpath`` outside it. These are locked for the whole fit."""
    logger = trainer.loggers[0] if trainer.loggers else None
    root = getattr(logger, "root_dir", None) or getattr(logger, "save_dir", None) if logger is not None else None
    out = [(str(root), "--trainer.logger.init_args.save_dir")] if root else [
        (str(trainer.default_root_dir), "--trainer.default_root_dir")]
    callback = trainer.checkpoint_callback
    dirpath = getattr(callback, "dirpath", None)
    if dirpath:
        base = Path(out[0][0]).absolute()
        target = Path(dirpath).absolute()
        if target != base and base not in target.parents:
            out.append((str(dirpath), "--checkpoint.dirpath"))
    return out


def _missing_dirs(path: str | None) -> list[Path]:
    """``path`` and its ancestors that do not exist yet, deepest first."""
    out: list[Path] = []
    p = Path(path).absolute() if path else None
    while p is not None and not p.exists() and p != p.parent:
        out.append(p)
        p = p.parent
    return out


def _remove_fresh(dirs: list[Path], locked: list[Path] = ()) -> None:
    """Remove the directories ``dirs`` (deepest first, made by this run) if they hold nothing but
    Lightning's start-up files (and, in the folders of ``locked`` this run made, its lock file);
    anything else (a checkpoint) keeps them. Never removes a tree."""
    from flatplay.atomic import LOCK_NAME

    if dirs and dirs[0].is_dir():
        entries = list(dirs[0].iterdir())
        if any(e.is_dir() and any(x.is_file() for x in e.rglob("*")) or (not e.is_dir() and e.name not in STARTUP_FILES)
               for e in entries):
            return
        for e in entries:
            if e.is_file():
                e.unlink()
    for d in dirs:
        if not d.is_dir():
            continue
        for sub in sorted((x for x in d.rglob("*") if x.is_dir()), key=lambda x: -len(x.parts)):
            if not any(sub.iterdir()):
                sub.rmdir()
        if d in locked and [p.name for p in d.iterdir()] == [LOCK_NAME]:
            (d / LOCK_NAME).unlink()  # still held: a newcomer would lock a new file, and this run ends now
        if not any(d.iterdir()):
            d.rmdir()


def _shown(path: str | None) -> str:
    """``path`` as the user can find it: relative paths say they are relative to the current directory."""
    if not path:
        return "(none)"
    return path if os.path.isabs(path) else f"{path} (relative to {os.getcwd()})"


def make_cli(argv: list[str], run: bool = True, startup: StartupOutput | None = None) -> LightningCLI:
    from jsonargparse import lazy_instance
    from lightning.pytorch.loggers import CSVLogger

    # imported so that their short names (--model FlatnetModule) resolve as Lightning subclasses
    from train.datamodules import ClipRendersDataModule, DigitsGridDataModule  # noqa: F401
    from train.flatnet_module import FlatnetModule  # noqa: F401

    from train.resume import RngStateCallback

    # RngStateCallback: a trainer default callback is always present (resume is bit-identical, train.resume)
    defaults = {"logger": lazy_instance(CSVLogger, save_dir="runs/train"), "log_every_n_steps": 10,
                "callbacks": [RngStateCallback()]}
    # exit_on_error=False (every parser): a parse error is raised, and run() reports it as one line
    quiet = {"exit_on_error": False}
    return TrainCLI(subclass_mode_model=True, subclass_mode_data=True, args=argv, run=run, startup=startup,
                    trainer_defaults=defaults, save_config_callback=_fit_only_save_config(),
                    save_config_kwargs={"overwrite": True},
                    parser_kwargs={"prog": "flatplay train", **quiet, **{name: quiet for name in SUBCOMMANDS}})


def run(argv: list[str]) -> None:
    """Run ``flatplay train`` with ``argv`` (a subcommand first). A parse error (an unknown option or
    class_path, a bad value, a config file that is not YAML) is a one-line FlatplayError."""
    from jsonargparse import ArgumentError

    from flatplay.errors import ConfigError, argument_error_line

    check_config_files(argv)
    # Lightning 2.6 calls jsonargparse APIs that jsonargparse 4.49+ deprecates: not the user's concern
    os.environ.setdefault("JSONARGPARSE_DEPRECATION_WARNINGS", "off")
    with warnings.catch_warnings():  # flatplay passes its own argv on purpose
        warnings.filterwarnings("ignore", message=".*args parameter is intended.*")
        try:
            with StartupOutput() as startup:
                make_cli(argv, startup=startup)
        except ArgumentError as e:
            raise ConfigError(argument_error_line(str(e))) from None


def check_config_files(argv: list[str]) -> None:
    """Each ``--config FILE`` that names a file must be readable YAML (UTF-8) holding a mapping: a
    problem is one line with the file (and the line and column of a syntax error), from the one
    checker plan and sweep use too (:func:`flatplay.errors.check_config_files`)."""
    from flatplay.errors import check_config_files as check

    check(argv, holds="model, data, trainer")
