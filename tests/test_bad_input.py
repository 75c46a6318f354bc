"""Every bad input ends in one ``error:`` line naming the field, exit code 2, no traceback.

Commands run in-process (``r2r_cli.main.main`` with argv), so the table stays fast; each row
must be refused before any training or evaluation starts.
"""

from __future__ import annotations

import io
import json
import zipfile

import numpy as np
import pytest
from cli_runner import run_cli as run_cli_full


def run_cli(args: list[str]) -> tuple[int, str]:
    """(exit code, stderr) of ``r2r <args>`` run in this process."""
    code, _, err = run_cli_full(args)
    return code, err


@pytest.fixture(scope="module")
def files(tmp_path_factory):
    """Broken inputs on disk: zips, run dirs, metrics files."""
    d = tmp_path_factory.mktemp("bad")
    (d / "random.zip").write_bytes(bytes(range(256)) * 16)
    buf = io.BytesIO()
    with zipfile.ZipFile(buf, "w") as z:
        z.writestr("data", "{}" * 500)
        z.writestr("policy.pth", b"x" * 2000)
    (d / "truncated.zip").write_bytes(buf.getvalue()[:700])
    (d / "nopolicy.zip").write_bytes(buf.getvalue())
    broken = d / "broken_latest"
    (broken / "checkpoints").mkdir(parents=True)
    (broken / "config.yaml").write_text("algo: {name: sac}\nseed: 1\n")
    (broken / "checkpoints" / "latest.json").write_text("{broken")
    outside = d / "outside_latest"
    (outside / "checkpoints").mkdir(parents=True)
    (outside / "config.yaml").write_text("algo: {name: sac}\n")
    (outside / "checkpoints" / "latest.json").write_text('{"timesteps": 1, "path": "../../.."}')
    corrupt = d / "corrupt_state"
    (corrupt / "checkpoints" / "step_1").mkdir(parents=True)
    (corrupt / "config.yaml").write_text("algo: {name: sac}\n")
    (corrupt / "checkpoints" / "latest.json").write_text('{"timesteps": 1, "path": "step_1"}')
    (corrupt / "checkpoints" / "step_1" / "state.npz").write_bytes(b"PK\x03\x04 not really")
    (d / "noconfig").mkdir()
    np.savez(d / "narrow_actor.npz", n_layers=np.asarray(2), activation=np.asarray("ELU"),
             W0=np.zeros((22, 8), np.float32), b0=np.zeros(8, np.float32), W1=np.zeros((8, 3), np.float32),
             b1=np.zeros(3, np.float32))
    for name, content in (("nomean", '{"lqr": {"tension_mae": {"std": 0.1}}}'), ("notjson", "not json{"),
                          ("notdict", "[1, 2]"), ("strmean", '{"lqr": {"tension_mae": {"mean": "x", "std": 1}}}')):
        (d / name).mkdir()
        (d / name / "metrics.json").write_text(content)
        (d / name / "run.json").write_text(json.dumps({"case": "nominal"}))
    return d


# (command and overrides, the field the message must name); {d} is the files fixture's folder
CASES = [
    # export
    ("export checkpoint={d}/random.zip", "checkpoint="),
    ("export checkpoint={d}/truncated.zip", "checkpoint="),
    ("export checkpoint={d}/nopolicy.zip", "checkpoint="),
    ("export checkpoint={d}/missing.zip", "checkpoint="),
    ("export checkpoint={d}/random.zip n_verify=0", "n_verify"),
    ("export checkpoint={d}/random.zip n_verify=abc", "n_verify"),
    ("export checkpoint={d}/random.zip atol=nan", "atol"),
    ("export checkpoint={d}/random.zip atol=-1", "atol"),
    ("export checkpoint={d}/random.zip seed=-3", "seed"),
    ("export checkpoint={d}/random.zip onnx=maybe", "onnx"),
    ("export", "checkpoint"),
    # train
    ("train resume={d}/broken_latest", "latest.json"),
    ("train resume={d}/outside_latest", "outside"),
    ("train resume={d}/corrupt_state", "state"),
    ("train resume={d}/noconfig", "resume="),
    ("train resume={d}/broken_latest algo.total_timesteps=9000", "algo.total_timesteps"),
    ("train seed=-1", "seed"),
    ("train algo=residual_sac algo.base=pid", "algo.base=pid"),
    ("train algo=residual_sac_lqr algo.residual_scale=2", "algo.residual_scale=2"),
    ("train algo=residual_sac algo.residual_scale=0.5", "algo.residual_scale=0.5"),
    ("train algo=residual_sac algo.n_step=0", "algo.n_step=0"),
    ("train algo=residual_sac algo.obs_transform.keep=[speed]", "algo.obs_transform.keep"),
    ("train algo=apg algo.objective=mean", "algo.objective=mean"),
    ("train algo=apg algo.num_envs=0", "algo.num_envs=0"),
    ("train algo=apg algo.bptt_window=0", "algo.bptt_window=0"),
    ("train algo=apg algo.grad_decay=1.5", "algo.grad_decay=1.5"),
    ("train algo=apg algo.polyak=1", "algo.polyak=1"),
    ("train algo=apg algo.linear_path=maybe", "algo.linear_path"),
    ("train algo=apg algo.select_on=best", "algo.select_on=best"),
    ("train algo=apg algo.log_cost_offset=0", "algo.log_cost_offset=0"),
    ("train algo=apg algo.log_cost_offset_final=-1", "algo.log_cost_offset_final=-1"),
    ("train algo=apg_line_mae algo.tension_abs_deadband=-0.01", "algo.tension_abs_deadband=-0.01"),
    ("train algo=apg algo.state_grad_clip=0", "algo.state_grad_clip=0"),
    ("train algo=apg algo.backtracking=-1", "algo.backtracking=-1"),
    ("train algo=apg algo.tension_abs_weight=-1", "algo.tension_abs_weight=-1"),
    ("train algo=apg algo.tension_abs_deadband=nan", "algo.tension_abs_deadband=nan"),
    ("train algo=apg algo.tension_abs_step_weight=0", "algo.tension_abs_step_weight=0"),
    ("train algo=apg algo.velocity_weight_scale=0", "algo.velocity_weight_scale=0"),
    ("train algo=apg algo.velocity_weight_scale=-2", "algo.velocity_weight_scale=-2"),
    ("train algo=apg algo.init_actor=/nonexistent/actor.npz", "algo.init_actor=/nonexistent/actor.npz"),
    ("train algo=apg algo.init_actor={d}/narrow_actor.npz", "algo.init_actor="),
    ("train algo=apg algo.init_actor={d}/random.zip", "algo.init_actor="),
    ("train algo=apg algo.linear_units.tension_error=-0.01", "algo.linear_units.tension_error=-0.01"),
    ("train algo=apg algo.learning_rate=-1", "algo.learning_rate=-1"),
    ("train algo=apg algo.grad_clip=nan", "algo.grad_clip"),
    ("train algo=apg algo.obs_transform.tension_error=0", "algo.obs_transform.tension_error=0"),
    ("train seed=abc", "seed"),
    ("train torch_threads=0", "torch_threads"),
    ("train algo.ent_coef=auto_abc", "algo.ent_coef"),
    ("train algo.ent_coef=-1", "algo.ent_coef"),
    ("train algo.ent_coef=auto_-0.1", "algo.ent_coef"),
    ("train algo.device=tpu", "algo.device"),
    ("train algo.learning_rate=inf", "algo.learning_rate"),
    ("train algo.learning_rate=0", "algo.learning_rate"),
    ("train algo.gamma=nan", "algo.gamma"),
    ("train algo.gamma=1.5", "algo.gamma"),
    ("train algo.tau=0", "algo.tau"),
    ("train algo.batch_size=0", "algo.batch_size"),
    ("train algo.total_timesteps=0", "algo.total_timesteps"),
    ("train algo.net_arch=[]", "algo.net_arch"),
    ("train algo.activation=sigmoid", "algo.activation"),
    ("train task.reward.scale=nan", "task.reward.scale"),
    ("train final_eval.cases=[foo]", "final_eval.cases"),
    ("train final_eval.n_episodes=0", "final_eval.n_episodes"),
    ("train eval.freq=0", "eval.freq"),
    ("train checkpoint.freq=0", "checkpoint.freq"),
    ("train curriculum.name=../../outside", "curriculum.name"),
    ("train curriculum.phases.0.tension_range=[30]", "tension_range"),
    ("train curriculum.phases.0.tension_range=[33,27]", "tension_range"),
    ("train curriculum=nope", "curriculum"),
    ("train algo=nope", "algo"),
    ("train algo=fast_sac algo.tau=0", "algo.tau"),
    ("train algo=ppo algo.num_envs=0", "algo.num_envs"),
    ("train algo=mappo algo.base=lqr", "algo.base='lqr'"),
    ("train algo=isac algo.engine=jax", "algo.engine='jax'"),
    ("train algo=masac algo.tau=1.5", "algo.tau=1.5"),
    ("train algo=ippo algo.plants=[three_section,nope]", "algo.plants: 'nope'"),
    ("train algo=mappo curriculum=three_phase_line_dr", "curriculum.line_randomization"),
    ("eval controller=marl checkpoint=/nonexistent/run", "checkpoint=/nonexistent/run"),
    ("train notakey=1", "notakey"),
    # eval
    ("eval figure_episode=99", "figure_episode"),
    ("eval figure_episode=-1", "figure_episode"),
    ("eval case.reference.v0=nan", "case.reference.v0"),
    ("eval case.reference.tension=inf", "case.reference.tension"),
    ("eval case.seed=-1", "case.seed"),
    ("eval case.n_episodes=0", "case.n_episodes"),
    ("eval case=step case.stepped_section=9", "case.stepped_section"),
    ("eval case=step case.reference.steps.0.time=nan", "time"),
    ("eval controller=nope", "controller"),
    ("eval controller=sac checkpoint={d}/random.zip", "checkpoint="),
    ("eval controller=sac", "checkpoint"),
    ("eval plant.E=nan", "plant.E"),
    ("eval task.reward.scale=nan", "task.reward.scale"),
    ("eval figures=maybe", "figures"),
    # tune
    ("tune objective=foo", "objective"),
    ("tune episodes=0", "episodes"),
    ("tune maximize=perhaps", "maximize"),
    ("tune controller=feedforward", "controller"),
    # bound
    ("bound bound.rise_horizon=abc", "bound.rise_horizon"),
    ("bound bound.rise_horizon=0", "bound.rise_horizon"),
    ("bound bound.max_run_up=-1", "bound.max_run_up"),
    ("bound bound.torque_margin=nan", "bound.torque_margin"),
    ("bound bound.adjacent_limits=[0]", "bound.adjacent_limits"),
    ("bound bound.iterations=0", "bound.iterations"),
    ("bound bound.nope=1", "bound.nope"),
    ("bound case=mismatch_ea_high", "case.line.scale"),
    ("bound bound.front_step_mae=[0]", "bound.front_step_mae"),
    ("bound bound.front_step_mae=1.5", "bound.front_step_mae"),
    ("bound case=nominal bound.front_step_mae=[1.5]", "bound.front_step_mae"),
    ("bound case=nominal case.reference.v0=nan", "case.reference.v0"),
    # plant
    ("plant tension=-5", "tension"),
    ("plant tension=nan", "tension"),
    ("plant tension=1e12", "tension"),
    ("plant v0=0", "v0"),
    ("plant plant=nope", "plant"),
    # report
    ("report runs=[{d}/nomean] out={d}/rep", "metrics.json"),
    ("report runs=[{d}/notjson] out={d}/rep", "metrics.json"),
    ("report runs=[{d}/notdict] out={d}/rep", "metrics.json"),
    ("report runs=[{d}/strmean] out={d}/rep", "mean"),
    ("report runs=[{d}/missing] out={d}/rep", "runs="),
    ("report runs=[{d}/nomean] out={d}/rep episode=-1", "episode"),
    # ablate
    ("ablate preset=quick seed=42 algo.total_timesteps=0 ablate_dir={d}/abl", "algo.total_timesteps"),
    ("ablate preset=quick seed=42 curriculum.name=../../outside ablate_dir={d}/abl", "curriculum.name"),
    ("ablate ablation=nope", "ablation"),
    ("ablate only=[nope]", "only"),
]


@pytest.mark.parametrize("line,field", CASES, ids=[c[0].replace("{d}/", "") for c in CASES])
def test_bad_input_is_one_error_line(files, tmp_path, monkeypatch, line, field):
    monkeypatch.setenv("OMP_NUM_THREADS", "1")
    monkeypatch.delenv("R2R_DEBUG", raising=False)
    args = line.format(d=files).split()
    if args[0] in ("train", "eval", "tune", "bound", "export") and not any(a.startswith("hydra.") for a in args):
        args.append(f"hydra.run.dir={tmp_path / 'out'}")
    code, err = run_cli(args)
    lines = err.strip().splitlines()
    assert code == 2, (code, err[-800:])
    assert len(lines) == 1 and lines[0].startswith("error:"), err[-800:]
    assert field in lines[0], lines[0]
    assert "Traceback" not in err
    assert not (tmp_path / "out" / "summary.json").exists() and not (files.parent / "outside").exists()


# One row per class of bad input (issue 24): (command and overrides, the start of the one error
# line). Each is refused before any work: the jobs are stubbed (exit 99 if one ever started).
CLASSES = {
    "wrong type, typed field": [
        ("plant plant.dt=abc", "plant.dt='abc': must be a number"),
        ("eval case=nominal controller=lqr case.n_episodes=x", "case.n_episodes='x': must be an integer"),
        ("eval case.noise=maybe", "case.noise='maybe': must be true or false"),
        ("eval plant.dt=null", "plant.dt=null: must not be null"),
        ("train algo.net_arch=5", "algo.net_arch=5: must be a list"),
        ("train algo.net_arch=[a]", "algo.net_arch[0]='a': must be an integer"),
    ],
    "wrong type, untyped key": [
        ("train checkpoint.keep=abc", "checkpoint.keep='abc': must be an integer (its default is 2)"),
        ("train progress_bar=maybe", "progress_bar='maybe': must be true or false (its default is true)"),
        ("train algo=fast_sac algo.batch_size=abc", "algo.batch_size='abc': must be an integer (its default is 256)"),
        ("train algo=ppo algo.num_envs=abc", "algo.num_envs='abc': must be an integer (its default is 512)"),
        ("ablate algo=fast_sac algo.tau=abc", "algo.tau='abc': must be a number (its default is 0.005)"),
    ],
    "wrong type in a sweep": [
        ("eval -m case.n_episodes=1,x", "case.n_episodes='x': must be an integer"),
        ("train -m seed=1,abc", "seed='abc': must be an integer (its default is 42)"),
        ("ablate seed=42,abc", "seed='abc': must be an integer >= 0"),
    ],
    "count or index out of range": [
        ("train checkpoint.keep=-1", "checkpoint.keep=-1: must be an integer >= 1"),
        ("train eval.seed=-1", "eval.seed=-1: must be an integer >= 0"),
        ("bound bound.max_run_up=0", "bound.max_run_up=0: must be an integer >= 1"),
        ("train algo=ppo algo.actor.hidden_dims=[0]", "algo.actor.hidden_dims=[0]: must be one or more layer widths"),
        ("ablate seed=42,-1", "seed=-1: must be an integer >= 0"),
    ],
    "list of the wrong size or with repeats": [
        ("bound bound.adjacent_limits=[null,null]", "bound.adjacent_limits=[null, null]: each limit at most once"),
        ("eval task.tension_hard_limits=[1]", "task.tension_hard_limits=[1]: must be two finite numbers [low, high]"),
        ("train algo=fast_sac algo.seeds=[]", "algo.seeds=[]: must be a non-empty list of integer seeds >= 0"),
        ("train algo=fast_sac algo.seeds=[1,1]", "algo.seeds=[1, 1]: names a seed twice"),
        ("ablate seed=42,42", "seed=[42, 42]: names a seed twice"),
        ("ablate only=5", "only=5: must be a variant name or a list of them"),
        ("train algo=ppo algo.critic.hidden_dims=[]", "algo.critic.hidden_dims=[]: must be one or more layer widths"),
    ],
    "unknown choice": [
        ("eval hydra/launcher=nope", "hydra/launcher=nope: unknown choice; valid: basic,"),
        ("train -m hydra/launcher=nope seed=1,2", "hydra/launcher=nope: unknown choice"),
        ("ablate hydra/launcher=nope", "hydra/launcher=nope: unknown choice"),
        ("ablate curriculum=three_phase,nope", "curriculum=nope: unknown choice; valid: "),
        ("eval controllers=[lqr,nope]", "controllers: 'nope' is not a controller; valid: "),
        ("train algo=fast_sac algo.curricula=[vanilla,nope]", "algo.curricula: 'nope' is not a curriculum"),
        ("report runs=[{d}/nomean] out={d}/rep baselines=[nope]", "baselines: 'nope' is not a controller"),
        ("eval controller=sac checkpoint=zoo:nope", "checkpoint=zoo:nope: unknown zoo policy"),
    ],
    "unknown key": [
        ("eval plant.nope=1", "plant.nope: unknown key; keys there: name, n_sections,"),
        ("tune controller=pi grids.pi.nope=[1]", "grids.pi.nope: unknown key; keys there: kp, ki, kv"),
        ("train -m seed=1,2 nope=1", "nope: unknown key; keys there: plant, task, algo,"),
    ],
    "bad tuning grid": [
        ("tune controller=lqr grids.lqr.q_tension=[]", "grids.lqr.q_tension=[]: must be a non-empty list of finite numbers"),
        ("tune controller=lqr grids.lqr=null", "grids.lqr=null: must map parameters of controller lqr"),
        ("tune -m controller=lqr,pi grids.pi.kp=[]", "grids.pi.kp=[]: must be a non-empty list"),
    ],
    "CUDA asked for without CUDA": [
        ("train algo=sac algo.device=cuda", "algo.device='cuda': CUDA is not available on this machine; use cpu (or auto)"),
        ("train algo=ppo algo.device=cuda:0", "algo.device='cuda:0': CUDA is not available on this machine"),
        ("train algo=fast_sac +algo.device=cuda", "algo.device='cuda': CUDA is not available on this machine"),
        ("eval controller=sac checkpoint=zoo:three_phase_s43 controller.device=cuda",
         "controller.device='cuda': CUDA is not available on this machine"),
    ],
}
CLASS_ROWS = [(cls, line, start) for cls, rows in CLASSES.items() for line, start in rows]


@pytest.fixture
def no_work(monkeypatch):
    """Stub every command's work (a bad input must be refused before it) and hide CUDA."""
    import torch
    from r2r_cli import ablate_cmd, bound_cmd, eval_cmd, plant_cmd, train_cmd

    def started(*_args, **_kwargs):
        raise SystemExit(99)

    for module, names in ((train_cmd, ["run_train", "run_export"]), (eval_cmd, ["run_eval", "run_tune"]),
                          (bound_cmd, ["run_bound"]), (plant_cmd, ["print_plant"]),
                          (ablate_cmd, ["run_report", "ablate_job", "ablate_lockstep_job"])):
        for name in names:
            monkeypatch.setattr(module, name, started, raising=False)
    monkeypatch.setattr(torch.cuda, "is_available", lambda: False)


@pytest.mark.parametrize("cls,line,start", CLASS_ROWS, ids=[f"{c}: {line}" for c, line, _ in CLASS_ROWS])
def test_each_class_of_bad_input_is_one_error_line(files, tmp_path, monkeypatch, no_work, cls, line, start):
    monkeypatch.setenv("OMP_NUM_THREADS", "1")
    monkeypatch.delenv("R2R_DEBUG", raising=False)
    args = line.format(d=files).split()
    if args[0] in ("train", "eval", "tune", "bound", "export"):
        args.append(f"hydra.run.dir={tmp_path / 'out'}")
    if args[0] == "ablate":
        args.append(f"ablate_dir={tmp_path / 'abl'}")
    code, err = run_cli(args)
    lines = err.strip().splitlines()
    assert code == 2, (code, err[-800:])
    assert len(lines) == 1 and lines[0].startswith(f"error: {start}"), err[-800:]
    assert "Traceback" not in err and not (tmp_path / "abl").exists()


def test_an_uninstalled_launcher_plugin_is_refused_before_the_ablation(files, tmp_path, no_work):
    try:
        import hydra_plugins.hydra_submitit_launcher  # noqa: F401
        pytest.skip("the submitit launcher is installed here")
    except ImportError:
        pass
    code, err = run_cli(["ablate", "hydra/launcher=slurm", f"ablate_dir={tmp_path / 'abl'}"])
    assert code == 2 and err.strip() == ("error: hydra/launcher=slurm: needs the config "
                                         "hydra/launcher/submitit_slurm, which is not installed (a Hydra plugin: "
                                         "see conf/hydra/launcher/slurm.yaml)"), err
    assert not (tmp_path / "abl").exists()


def test_every_configuration_error_derives_from_config_error():
    from r2r_toolkit.controllers.factory import ControllerConfigError
    from r2r_toolkit.errors import CheckpointError, ConfigError
    from r2r_toolkit.plant import PlantConfigError
    from r2r_toolkit.task import ReferenceConfigError, TaskConfigError
    from r2r_toolkit.task.mismatch import CaseLineError
    from r2r_toolkit.training.curriculum import CurriculumError
    from r2r_toolkit.zoo import ZooError

    assert issubclass(ConfigError, ValueError)  # `except ValueError` written before still catches them
    for cls in (TaskConfigError, ReferenceConfigError, CurriculumError, ControllerConfigError, PlantConfigError,
                CaseLineError, ZooError, CheckpointError):
        assert issubclass(cls, ConfigError), cls


def test_a_cuda_device_is_taken_where_there_is_one_and_its_index_checked(monkeypatch):
    import torch
    from r2r_cli.checks import check_device

    from r2r_toolkit.errors import ConfigError

    monkeypatch.setattr(torch.cuda, "is_available", lambda: True)
    monkeypatch.setattr(torch.cuda, "device_count", lambda: 1)
    assert check_device("algo.device", "cuda") == "cuda" and check_device("algo.device", "cuda:0") == "cuda:0"
    with pytest.raises(ConfigError, match=r"^algo.device='cuda:1': this machine has 1 CUDA device\(s\): cuda:0..cuda:0$"):
        check_device("algo.device", "cuda:1")
