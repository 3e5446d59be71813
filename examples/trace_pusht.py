"""Trace what a Push-T policy (state or image) emits tick by tick, and summarise where its failures spend their ticks.

    python examples/trace_pusht.py --checkpoint <work>/train/tdp/checkpoints/012000/pretrained_model \\
        --seeds 50000 50060 [--overrides boundary_candidates=8,candidate_selection=nearest] [--out trace.json]

Each episode runs clean from ``reset(seed)`` with the checkpoint loaded as ``lerobot-eval`` loads it
(``PolicyDriver``: its processors and CLI-style overrides). Printed per policy: success, avg max reward, the share
of ticks the agent stands still (< 1 px), the action's change per tick at chunk boundaries and inside chunks, how
far the action leads the agent it was chosen from (the expert's demonstrations: ``--lead_of_dataset``), and for
the failures that never reach a reward of 0.5, the boundary jump and how often the block still moves after
tick 150 (a pusher that wanders between plans moves but does not push).

    python examples/trace_pusht.py --hold_still --seeds 100000 100100 \\
        --compare_with examples/results/pusht_image_cpu.json

``--hold_still`` runs no policy: the agent is held where it starts, which scores the T's overlap at reset. With
``--compare_with`` a benchmark results file on the same seeds gets, per policy, its clean avg max reward above
holding still and how many episodes beat it by more than 0.05 and 0.2 (whether a policy pushes at all).
``--disturbed`` holds the agent still in ``--env.type=pusht_disturbed`` (its default kicks, the benchmarks'), and
rates the results file's disturbed episodes: what the kicks alone give an agent that does not move.

    python examples/trace_pusht.py --hold_still --kept_under_kicks --seeds 100000 100100 \
        --compare_with examples/results/pusht_image_cpu.json --against diffusion_n_obs1

``--kept_under_kicks`` holds still both ways and gives, per policy, the share of its clean gain over holding still
that it keeps under the kicks (a policy that pushes further has more for a kick to undo, so the share, not the
drop, says which reacts better), with a 95 % bootstrap interval over the seeds; ``--against`` adds each policy's
share minus that policy's, on the same resamples.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np

from lerobot_tdp.dagger import PolicyDriver
from lerobot_tdp.envs.pusht import make_pusht_env, observation_to_frame

STILL_PX = 1.0


def trace_episode(driver: PolicyDriver, env, seed: int) -> dict:
    obs, _ = env.reset(seed=seed)
    driver.reset(seed)
    actions, agent, block, rewards, seen_agent = [], [], [], [], []
    terminated = truncated = False
    while not (terminated or truncated):
        seen_agent.append(np.asarray(obs["agent_pos"], dtype=float).tolist())  # where the agent was when it chose
        action = driver(observation_to_frame(obs))
        obs, reward, terminated, truncated, _ = env.step(action)
        sim = env.unwrapped
        actions.append(action.tolist())
        agent.append(list(sim.agent.position))
        block.append([*sim.block.position, sim.block.angle])
        rewards.append(float(reward))
    return {
        "seed": seed,
        "actions": actions,
        "agent": agent,
        "seen_agent": seen_agent,
        "block": block,
        "reward": rewards,
        "success": terminated,
    }


def action_lead_px(actions: np.ndarray, agent: np.ndarray) -> np.ndarray:
    """Per tick, the distance (px) from the agent's position when an action was chosen to that action, the target
    it is driven to: a policy that copies its observed position (copycat) leads by ~0 and stands still."""
    return np.linalg.norm(actions - agent, axis=1)  # (T,)


def hold_still_episode(env, seed: int) -> dict:
    obs, _ = env.reset(seed=seed)
    start = np.asarray(obs["agent_pos"], dtype=np.float32)  # the action is the agent's target position
    rewards, terminated, truncated = [], False, False
    while not (terminated or truncated):
        obs, reward, terminated, truncated, _ = env.step(start)
        rewards.append(float(reward))
    return {"seed": seed, "max_reward": max(rewards), "success": terminated}


def make_kicked_state_env():
    """State Push-T with the kicks of ``--env.type=pusht_disturbed`` at its defaults (the benchmarks' tiers)."""
    from lerobot_tdp.envs.configs import PushtDisturbedEnv, make_kicked_pusht

    config = PushtDisturbedEnv(obs_type="environment_state_agent_pos")
    return make_kicked_pusht(config.gym_kwargs, config.schedule)


def gains_over(baseline: list[float], results: dict, condition: str = "clean") -> dict:
    """Per policy of a benchmark ``results`` file: how far its ``condition`` episodes' max rewards rise above
    ``baseline``'s, seed by seed (both from the same first seed, and in the same condition: the disturbed
    episodes' kicks move the block, so a clean baseline does not rate them)."""
    held = np.array(baseline)  # (N,)
    gains = {}
    for name, entry in results["policies"].items():
        if condition not in entry:
            continue
        reached = np.array(entry[condition]["episodes"]["max_reward"])  # (M,)
        if len(reached) != len(held):
            raise ValueError(f"{name}: {len(reached)} {condition} episodes, but the baseline ran {len(held)} seeds")
        gain = reached - held  # (N,)
        gains[name] = {
            "avg_max_reward": float(reached.mean()),
            "gain_over_holding_still": float(gain.mean()),
            "episodes_gaining_over_0.05": int((gain > 0.05).sum()),
            "episodes_gaining_over_0.2": int((gain > 0.2).sum()),
        }
    return gains


def share_kept(
    still: dict[str, list[float]],
    results: dict,
    against: str | None = None,
    num_resamples: int = 10_000,
    seed: int = 0,
) -> dict:
    """Per policy of ``results`` with both conditions: the share of its clean gain over holding still (``still``:
    max reward per seed, clean and disturbed) that it keeps under the kicks, with a 95 % bootstrap interval over
    the seeds (both sums resampled together); with ``against``, each policy's share minus its share on the same
    resamples (paired: every policy meets the same seeds).

        share = Σ_j (m_disturbed(j) − h_disturbed(j)) / Σ_j (m_clean(j) − h_clean(j))
    """
    held = {c: np.asarray(still[c], dtype=float) for c in ("clean", "disturbed")}  # each (N,)
    n = len(held["clean"])
    picks = np.random.default_rng(seed).integers(0, n, (num_resamples, n))  # (R, N), one draw for every policy
    shares, resampled = {}, {}
    for name, entry in results["policies"].items():
        if "clean" not in entry or "disturbed" not in entry:
            continue
        per_seed = {}  # the gain over holding still, seed by seed
        for condition, h in held.items():
            reached = np.asarray(entry[condition]["episodes"]["max_reward"], dtype=float)  # (N,)
            if len(reached) != n:
                raise ValueError(f"{name}: {len(reached)} {condition} episodes, but holding still ran {n} seeds")
            per_seed[condition] = reached - h  # (N,)
        resampled[name] = per_seed["disturbed"][picks].sum(axis=1) / per_seed["clean"][picks].sum(axis=1)  # (R,)
        shares[name] = {
            "gain_clean": float(per_seed["clean"].mean()),
            "gain_disturbed": float(per_seed["disturbed"].mean()),
            "share_kept": float(per_seed["disturbed"].sum() / per_seed["clean"].sum()),
            "share_kept_ci95": [float(np.percentile(resampled[name], q)) for q in (2.5, 97.5)],
        }
    if against is not None:
        if against not in resampled:
            raise ValueError(
                f"--against {against!r}: not a policy of the results with both conditions {sorted(shares)}"
            )
        for name, entry in shares.items():
            difference = resampled[name] - resampled[against]  # (R,)
            entry[f"share_kept_minus_{against}"] = entry["share_kept"] - shares[against]["share_kept"]
            entry[f"share_kept_minus_{against}_ci95"] = [float(np.percentile(difference, q)) for q in (2.5, 97.5)]
    return shares


def dataset_lead(root: Path) -> dict:
    """How far the demonstrations' actions lead the agent position recorded beside them (``action_lead_px``), and
    how much their action changes from one tick to the next within an episode."""
    from lerobot.datasets import LeRobotDataset

    data = LeRobotDataset("local/pusht", root=root).hf_dataset.with_format("numpy")
    actions, agent = np.stack(data["action"]), np.stack(data["observation.state"])  # (N, 2) each
    same_episode = np.diff(np.asarray(data["episode_index"])) == 0  # (N-1,)
    change = np.linalg.norm(np.diff(actions, axis=0), axis=1)[same_episode]  # px per tick
    return {
        "frames": len(actions),
        "action_lead_px": float(action_lead_px(actions, agent).mean()),
        "action_change_px_per_tick": float(change.mean()),
    }


def summarise(episodes: list[dict], chunk: int) -> dict:
    still, boundary_jump, inside_jump, stuck, lead = [], [], [], [], []
    lead_by_tick = [[] for _ in range(chunk)]  # the lead j ticks into a chunk, over every episode's chunks
    for ep in episodes:
        actions, agent, block = (np.array(ep[k]) for k in ("actions", "agent", "block"))
        if "seen_agent" in ep:  # traces written before 2026-12-23 lack it
            ticks = action_lead_px(actions, np.array(ep["seen_agent"]))  # (T,)
            lead.append(float(ticks.mean()))
            for j in range(chunk):
                lead_by_tick[j].extend(ticks[j::chunk])
        speed = np.linalg.norm(np.diff(agent, axis=0), axis=1)  # (T-1,) px per tick
        jump = np.linalg.norm(np.diff(actions, axis=0), axis=1)  # (T-1,) change of the action
        at_boundary = np.arange(1, len(actions)) % chunk == 0
        still.append(float(np.mean(speed < STILL_PX)))
        boundary_jump.append(float(jump[at_boundary].mean()))
        inside_jump.append(float(jump[~at_boundary].mean()))
        if not ep["success"] and max(ep["reward"]) < 0.5:
            block_moves = np.linalg.norm(np.diff(block[:, :2], axis=0), axis=1)[150:] > 0.5
            stuck.append((boundary_jump[-1], float(block_moves.mean()) if block_moves.size else 0.0))
    success = np.array([ep["success"] for ep in episodes])
    return {
        "episodes": len(episodes),
        "success": float(success.mean()),
        "avg_max_reward": float(np.mean([max(ep["reward"]) for ep in episodes])),
        "still_all": float(np.mean(still)),
        "still_failures": float(np.mean(np.array(still)[~success])) if (~success).any() else None,
        "boundary_jump_px": float(np.mean(boundary_jump)),
        "inside_jump_px": float(np.mean(inside_jump)),
        "action_lead_px": float(np.mean(lead)) if lead else None,
        "action_lead_px_by_chunk_tick": [round(float(np.mean(t)), 1) for t in lead_by_tick] if lead else None,
        "failures_below_half": len(stuck),
        "failures_below_half_boundary_jump_px": float(np.mean([s[0] for s in stuck])) if stuck else None,
        "failures_below_half_block_moving_after_150": float(np.mean([s[1] for s in stuck])) if stuck else None,
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--checkpoint", type=Path, default=None, help="the policy to trace (not with --hold_still)")
    parser.add_argument("--hold_still", action="store_true", help="run no policy: hold the agent where it starts")
    parser.add_argument("--compare_with", type=Path, default=None, help="with --hold_still: a results file to rate")
    parser.add_argument("--disturbed", action="store_true", help="with --hold_still: hold still under the kicks")
    parser.add_argument(
        "--kept_under_kicks", action="store_true", help="with --compare_with: the share of each gain the kicks leave"
    )
    parser.add_argument("--against", default=None, help="with --kept_under_kicks: the policy to pair the shares with")
    parser.add_argument("--seeds", type=int, nargs=2, default=(50000, 50060), metavar=("FIRST", "END"))
    parser.add_argument("--overrides", default="", help="policy config overrides, e.g. boundary_candidates=8,k=2")
    parser.add_argument("--out", type=Path, default=None, help="write every tick of every episode as JSON")
    parser.add_argument("--lead_of_dataset", type=Path, default=None, help="a Push-T dataset root: its actions' lead")
    args = parser.parse_args()
    if args.lead_of_dataset:
        print(json.dumps(dataset_lead(args.lead_of_dataset), indent=2))
        return
    if args.hold_still == (args.checkpoint is not None):
        parser.error("give either --checkpoint, --hold_still or --lead_of_dataset")
    if (args.compare_with or args.disturbed) and not args.hold_still:
        parser.error("--compare_with and --disturbed go with --hold_still")
    if (args.kept_under_kicks and (not args.compare_with or args.disturbed)) or (
        args.against and not args.kept_under_kicks
    ):
        parser.error("--kept_under_kicks goes with --compare_with (it holds still both ways), --against with it")
    if args.kept_under_kicks:
        envs = {"clean": make_pusht_env("state"), "disturbed": make_kicked_state_env()}
        still = {c: [hold_still_episode(env, s)["max_reward"] for s in range(*args.seeds)] for c, env in envs.items()}
        results = json.loads(args.compare_with.read_text())
        summary = {c: {"avg_max_reward_holding_still": float(np.mean(r))} for c, r in still.items()}
        print(json.dumps({**summary, "policies": share_kept(still, results, args.against)}, indent=2))
        return
    if args.hold_still:
        env = make_kicked_state_env() if args.disturbed else make_pusht_env("state")
        held = [hold_still_episode(env, seed) for seed in range(*args.seeds)]
        rewards = [ep["max_reward"] for ep in held]
        summary = {"episodes": len(held), "success": float(np.mean([ep["success"] for ep in held]))}
        summary["avg_max_reward"] = float(np.mean(rewards))
        if args.compare_with:
            condition = "disturbed" if args.disturbed else "clean"
            summary["policies"] = gains_over(rewards, json.loads(args.compare_with.read_text()), condition)
        print(json.dumps(summary, indent=2))
        return
    driver = PolicyDriver(args.checkpoint, tuple(f"--{o}" for o in args.overrides.split(",") if o))
    env = make_pusht_env("image" if driver.image_keys else "state")  # what the checkpoint was trained on
    episodes = [trace_episode(driver, env, seed) for seed in range(*args.seeds)]
    if args.out:
        args.out.write_text(json.dumps(episodes))
    print(json.dumps(summarise(episodes, driver.policy.config.n_action_steps), indent=2))


if __name__ == "__main__":
    main()
