"""``evaluate``: the default task. Runs the configured trials and writes every result.

Into the run folder: ``trials.csv`` and ``steps.csv`` (as each trial ends), ``summary.csv`` and
``summary.md`` (the aggregate table), ``config.yaml`` (the resolved config) and
``trajectories.png`` (the paths over the concentration map).
"""

from __future__ import annotations

import csv
import logging
import math
from dataclasses import dataclass

from omegaconf import OmegaConf
from omegaconf.errors import OmegaConfBaseException

from oslkit import hookimpl
from oslkit.errors import OslkitError
from oslkit.metrics import summarize, summary_markdown
from oslkit.progress import ProgressBar
from oslkit.recording import DecisionRecorder, TrialRecorder, atomic_write_text, write_summary
from oslkit.tasks import Task
from oslkit.types import Outcome

log = logging.getLogger("oslkit.evaluate")


@dataclass
class EvaluateConfig:
    """No settings of its own: trials, limits and outputs are under ``episode`` and ``output``."""


class EvaluateTask(Task):
    Config = EvaluateConfig

    def run(self, session) -> int:
        run, run_dir = session.run, session.run_dir
        if run.output.skip_complete and run_dir is not None and finished_here(session):
            log.info("experiment %s: %s already holds this run, finished (output.skip_complete)",
                     run.experiment, run_dir)
            return 0
        pipeline = session.pipeline
        area = pipeline.world.area
        log.info("experiment %s: %d trials of policy %s %s (%s)", run.experiment,
                 run.episode.trials, pipeline.policy.name, _where(pipeline), area.describe())
        observers = []
        if run_dir is not None:
            atomic_write_text(run_dir / "config.yaml", OmegaConf.to_yaml(session.cfg, resolve=True))
            observers.append(TrialRecorder(run_dir, steps=run.output.records))
            observers.append(DecisionRecorder(run_dir))
        spec = session.episode_spec()
        period, why = session.decision_period()
        if period > 1:
            log.info("the policy decides every %d steps (%s); robots hold their action in "
                     "between; episode.decision_period_steps=1 decides every step", period, why)
        batches = math.ceil(run.episode.trials / (run.episode.batch_size or run.episode.trials))
        observers.append(ProgressBar(spec.max_steps * batches, run.episode.trials,
                                     enabled=run.output.progress))
        for obs in observers:
            session.pm.register(obs)
        try:
            results = session.run_trials()
        except KeyboardInterrupt as exc:  # Ctrl-C, SIGTERM (oslkit.errors.Terminated), q Enter
            self._keep_finished(session, "interrupted")
            return getattr(exc, "exit_status", 130)
        except OslkitError:
            # a service failed mid-run (ServiceError): the message is the app's to print; the
            # trials that finished are on disk and summarised
            self._keep_finished(session, "stopped")
            raise
        finally:
            for obs in observers:
                session.pm.unregister(obs)
        summary = summarize(results, run.experiment)
        log.info("results\n%s", summary_markdown([summary]))
        _warn_if_mostly_fallback(summary)
        if run_dir is not None:
            write_summary(summary, run_dir)
            if run.output.plot:
                # imported here: matplotlib costs every process ~0.4 s at start, and a run
                # with output.plot=false (or a sweep worker's other jobs) never draws
                from oslkit.plotting import plot_trajectories

                plot_trajectories(pipeline.world, results, run_dir / "trajectories.png",
                                  title=run.experiment,
                                  success_radius_units=spec.success_radius_units,
                                  max_trials=run.output.max_plotted_trials)
            log.info("outputs in %s", run_dir)
        return 0

    @staticmethod
    def _keep_finished(session, why: str) -> None:
        """Say what an unfinished run kept, and summarise it. A run that stopped before any
        trial ended says nothing here: its error (the app prints it) is its last line."""
        run, run_dir = session.run, session.run_dir
        results = list(getattr(session, "results", []))
        line = kept_line(why, results, run.episode.trials, run_dir, run.output.records)
        if line:
            log.warning("%s", line)
        if results and run_dir is not None:
            write_summary(summarize(results, run.experiment), run_dir)


def kept_line(why: str, results, n_trials: int, run_dir, records: bool) -> str | None:
    """The one line an interrupted or stopped run says about the trials it kept, or None when
    a stopped run had ended none (then its error says it all). Aborted trials (a stale
    sensor, the operator's abort key) are kept with their reason but did not finish: they are
    counted apart."""
    aborted = sum(r.outcome == Outcome.ABORTED for r in results)
    finished = len(results) - aborted
    if not results:
        if why == "stopped":
            return None
        where = f" ({run_dir} holds the run's config and log)" if run_dir is not None else ""
        return f"{why} before any trial ended: no trial was kept{where}"
    files = "trials.csv, steps.csv" if records else "trials.csv"
    where = f" in {run_dir} ({files})" if run_dir is not None else ""
    line = f"{why}: {finished} of {n_trials} trials had finished and are kept{where}"
    if aborted:
        line += (f"; {aborted} more {'was' if aborted == 1 else 'were'} aborted "
                 f"(kept in trials.csv with the reason)")
    return line


def _where(pipeline) -> str:
    """Where the trials run, for the start line: the simulated plume, or the platform when
    there is none (an arena run on a robot)."""
    plume = pipeline.plume_source
    if plume is not None and plume.name != "none":
        return f"on {plume.name}"
    return f"on platform {pipeline.platform.name}, no simulated plume"


def finished_here(session) -> bool:
    """Whether the session's run folder holds a finished run of the same config: a
    summary.csv of all its trials and a config.yaml equal to this one (outputs aside)."""
    run_dir = session.run_dir
    summary, saved = run_dir / "summary.csv", run_dir / "config.yaml"
    if not (summary.is_file() and saved.is_file()):
        return False
    try:
        with open(summary, newline="", encoding="utf-8") as fh:
            trials = int(next(csv.DictReader(fh))["trials"])
        before = OmegaConf.to_container(OmegaConf.load(saved), resolve=False)
    except (OSError, StopIteration, KeyError, ValueError, OmegaConfBaseException):
        return False
    now = OmegaConf.to_container(session.cfg, resolve=True)
    for cfg in (before, now):
        cfg.pop("output", None)
    return trials >= session.run.episode.trials and before == now


#: above this share of fallback decisions a results row is said to be the fallback's
FALLBACK_WARNING_SHARE = 0.2


def _warn_if_mostly_fallback(summary) -> None:
    share = summary.fallback_share
    if not math.isnan(share) and share > FALLBACK_WARNING_SHARE:  # NaN: no fallback at all
        log.warning("%d of %d decisions (%.0f %%) were the policy's fallback action, not its own: "
                    "this row says more about the fallback than about the policy (see the "
                    "fallback and llm_error columns of trials.csv / decisions.jsonl)",
                    summary.fallback_decisions, summary.decisions, 100 * share)


@hookimpl
def register_tasks(register):
    register("evaluate", EvaluateTask)
