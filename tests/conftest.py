"""Shared test fixtures: reference-data paths, and a private hydro-table cache per session; the
test tiers (the ``heavy`` marker, given here by file or node id: README, "Tests")."""

from __future__ import annotations

import os
import sys
from pathlib import Path

import pytest

DATA = Path(__file__).parent / "data"

# The heavy tier: tests that each take about a second or more on an idle 2-core machine
# (measured with --durations; README "Tests"). They carry the ``heavy`` marker, which the default
# suite deselects (pyproject addopts), and CI runs them in a second command: pytest -m heavy.
# An entry is a file (every test in it), a test function (every parametrization of it) or one
# node id with its parameters. The marker is set here, centrally, so that the files of tests/sd,
# tests/study and tests/reliability need no edit; tests/test_tiers.py checks that every entry
# still names a test.
HEAVY = (
    # subprocesses that compile the numba kernels into an empty cache
    "tests/sd/test_farfield_fast.py::test_the_real_space_blocks_do_not_depend_on_numba_compile_or_cache_state",
    # long Stokesian Dynamics runs and dense far-field checks
    "tests/sd/test_sd_dilute.py::test_low_concentration_matches_dilute_theory_reduced",
    "tests/sd/test_sd_dilute.py::test_a_pair_keeps_the_dilute_invariant_and_leaves_contact_on_the_dilute_sheet",
    "tests/sd/test_sd_dilute.py::test_a_pair_in_contact_moves_and_stresses_as_the_dilute_contact_law_says",
    "tests/sd/test_farfield.py::test_isolated_sphere_limits",
    "tests/sd/test_simulate.py::test_lagged_contacts_agree_with_exact_at_small_dt_and_keep_the_gap_at_large_dt",
    "tests/sd/test_simulate.py::test_checkpoint_resume_is_bit_identical",
    "tests/sd/test_simulate.py::test_contact_methods_keep_the_gap",
    "tests/sd/test_simulate.py::test_same_seed_gives_bit_identical_series",
    "tests/sd/test_simulate.py::test_a_halved_step_reuses_the_system_of_its_start[iterative]",
    "tests/sd/test_farfield.py::test_symmetric_and_positive_definite",
    "tests/sd/test_farfield.py::test_direct_image_sum_agrees",
    "tests/test_trajectory.py::test_a_simulation_writes_a_trajectory",
    # whole runs on both solver paths, and an iterative run killed and resumed
    "tests/sd/test_solver_setting.py::test_a_run_on_the_iterative_path_follows_the_dense_run",
    "tests/sd/test_solver_setting.py::test_an_iterative_run_resumes_bit_identically",
    "tests/sd/test_solver_setting.py::test_friction_cascade_runs_and_matches_plain_where_nothing_wedges[iterative]",
    # the pinned runs recomputed from scratch, every shipped config's run ids
    "tests/test_pinned.py",
    # dask LocalCluster start-ups and a scheduler's connect timeout
    "tests/study/test_dask.py::test_dask_on_a_running_scheduler_stores_bit_identical_results",
    "tests/study/test_dask.py::test_failing_and_dying_runs_are_recorded_the_others_succeed_then_retried",
    "tests/study/test_dask.py::test_sigterm_stops_the_local_cluster_keeps_finished_runs_and_exits_130",
    "tests/study/test_dask.py::test_local_cluster_workers_run_with_thread_caps_and_the_environment_is_restored",
    "tests/study/test_dask.py::test_a_lost_scheduler_stops_the_sweep_keeping_finished_runs",
    "tests/reliability/test_executors.py::test_sd_runs_are_bit_identical_in_process_on_a_pool_and_on_dask_short",
    "tests/reliability/test_scheduler.py::test_a_web_server_as_scheduler_is_an_input_error_within_the_connect_timeout",
    # sweeps in subprocesses and process pools: kill -9, SIGTERM, dying workers, a full disk;
    # workers reporting progress (pool, dask), a migration killed at its renames
    "tests/study/test_progress.py",
    "tests/study/test_migrate.py::test_a_migration_killed_anywhere_loses_nothing_and_the_next_one_completes",
    "tests/study/test_sd_checkpoint.py",
    "tests/study/test_kill.py",
    "tests/reliability/test_orphans.py",
    "tests/study/test_sweep.py::test_workers_run_with_thread_caps_and_a_dying_worker_fails_only_its_run",
    "tests/study/test_sweep.py::test_one_and_two_jobs_store_identical_results",
    "tests/reliability/test_storage.py::test_disk_full_mid_sweep_one_line_exit_1_store_consistent_and_the_rerun_completes",
    "tests/reliability/test_input.py::test_config_names_from_odd_file_names_and_advisories_print_once",
    # dilute convergence studies, ensembles, many dilute points (and a fresh process's critical gap)
    "tests/dilute/test_stress.py::test_ensemble_agrees_with_semi_analytic",
    "tests/dilute/test_stress.py::test_convergence_with_tolerances",
    "tests/dilute/test_stress.py::test_extremes_are_finite_and_ordered",
    "tests/dilute/test_stress.py::test_friction_interpolates_between_slipping_and_rolling",
    "tests/dilute/test_pair.py::test_critical_roughness_sensitivity",
    "tests/test_extremes.py::test_dilute_finite_and_monotone_in_friction",
    "tests/test_extremes.py::test_dilute_n1_vanishes_as_zeta_approaches_the_critical_gap",
    "tests/test_cli_dilute.py::test_csv_rows_and_columns",
    "tests/test_cli_dilute.py::test_bad_input_exit_2[args0-critical]",
    "tests/study/test_fidelity.py::test_dilute_fidelity_rows_name_the_tolerances",
    # figures end to end: stores of SD runs swept first, movies, fresh interpreters importing figures
    "tests/study/test_figure_tradeoff.py",
    "tests/study/test_figures_sd.py",
    "tests/study/test_figures.py::test_figure_imports_neither_physics_nor_pyplot",
    "tests/study/test_figures.py::test_newest_model_version_is_the_default",
    "tests/study/test_figures.py::test_runs_differing_only_in_settings_must_be_chosen",
    "tests/study/test_dilute_kind.py::test_smoke_sweep_end_to_end_into_figure_2",
    "tests/test_show.py::test_save_and_movies",
)
HEAVY_MATCHED = pytest.StashKey[dict]()   # entry -> whether a collected test matched it, per file collected


def heavy_entry(nodeid: str) -> str | None:
    """The :data:`HEAVY` entry that covers the test ``nodeid`` (relative to the repository), if any."""
    for key in (nodeid, nodeid.split("[", 1)[0], nodeid.split("::", 1)[0]):
        if key in HEAVY:
            return key
    return None


def is_heavy(nodeid: str) -> bool:
    return heavy_entry(nodeid) is not None


@pytest.hookimpl(tryfirst=True)   # before -m deselects
def pytest_collection_modifyitems(config, items):
    files = {item.nodeid.split("::", 1)[0] for item in items}
    matched = {e: False for e in HEAVY if e.split("::", 1)[0] in files}
    for item in items:
        entry = heavy_entry(item.nodeid)
        if entry is not None:
            matched[entry] = True
            if item.get_closest_marker("slow") is None:   # a slow test stays out of both tiers
                item.add_marker(pytest.mark.heavy)
    config.stash[HEAVY_MATCHED] = matched


@pytest.fixture(scope="session", autouse=True)
def _private_cache(tmp_path_factory):
    """Keep the hydro-table cache of the test run out of the user's home; the workers of one
    pytest-xdist run share theirs (the cache writes atomically), so the table is built once."""
    base = tmp_path_factory.getbasetemp()
    cache = base.parent / "cache" if os.environ.get("PYTEST_XDIST_WORKER") else base / "cache"
    cache.mkdir(exist_ok=True)
    os.environ.setdefault("MONOSTRESS_CACHE_DIR", str(cache))
    yield


@pytest.fixture(scope="session")
def data_dir() -> Path:
    return DATA


@pytest.fixture
def cli(monkeypatch, capsys):
    """``cli(*args) -> (exit_code, stdout, stderr)`` through the real ``main()``."""
    from monostress.cli.main import main

    def run(*args: str):
        capsys.readouterr()
        monkeypatch.setattr(sys, "argv", ["monostress", *map(str, args)])
        try:
            main()
            code = 0
        except SystemExit as exc:
            code = exc.code if isinstance(exc.code, int) else (0 if exc.code is None else 1)
        out, err = capsys.readouterr()
        return code, out, err

    return run
