#!/usr/bin/env bash
# The main job on a fresh machine: set up, collect 100 Push-T expert demos, train TDP (small CPU preset)
# with lerobot-train, evaluate 20 episodes with lerobot-eval, print the score and where the videos are.
# About 30 minutes on 2 CPU cores. Re-running reuses the dataset and resumes or reuses the training run.
set -euo pipefail
cd "$(dirname "$0")/.."
OUT=${OUT:-outputs/quickstart}
STEPS=${STEPS:-5000}
EPISODES=${EPISODES:-100}
export HF_HUB_OFFLINE=1 HF_DATASETS_OFFLINE=1
start=$(date +%s)

bash examples/setup.sh
source .venv/bin/activate

if [ ! -f "$OUT/data/meta/collection.json" ]; then
  lerobot-tdp-collect --task=pusht --obs_type=state --num_episodes="$EPISODES" --seed=0 \
    --root="$OUT/data" --num_workers=2 --overwrite=true
fi

TRAIN_ARGS=(
  --policy.type=tdp
  --policy.down_dims='[64,128,256]'          # small CPU preset (paper-sized default: [256,512,1024])
  --policy.optimizer_lr=3e-4 --policy.scheduler_warmup_steps=200
  --policy.device=cpu --policy.push_to_hub=false
  --dataset.repo_id=local/pusht_state --dataset.root="$OUT/data"
  --steps="$STEPS" --batch_size=64 --num_workers=1 --save_freq=1000 --log_freq=250
  --seed=1000 --output_dir="$OUT/train" --job_name=tdp_pusht_quickstart
)
if [ -e "$OUT/train/checkpoints/last" ]; then
  done_steps=$(python -c "import json,sys; print(json.load(open(sys.argv[1]))['step'])" \
    "$OUT/train/checkpoints/last/training_state/training_step.json")
  if [ "$done_steps" -lt "$STEPS" ]; then
    lerobot-train --config_path="$OUT/train/checkpoints/last/pretrained_model/train_config.json" --resume=true
  fi
else
  rm -rf "$OUT/train"
  lerobot-train "${TRAIN_ARGS[@]}"
fi

rm -rf "$OUT/eval"
lerobot-eval --policy.path="$OUT/train/checkpoints/last/pretrained_model" \
  --env.type=pusht --env.obs_type=environment_state_agent_pos \
  --eval.n_episodes=20 --eval.batch_size=10 --eval.use_async_envs=false \
  --policy.device=cpu --seed=100000 --output_dir="$OUT/eval"

python - "$OUT/eval/eval_info.json" "$start" <<'PY'
import json, sys, time
info = json.load(open(sys.argv[1]))["overall"]
minutes = (time.time() - float(sys.argv[2])) / 60
print(f"\nTDP on Push-T (state), {info['n_episodes']} episodes: success {info['pc_success']:.1f} %, "
      f"avg max reward {info['avg_max_reward']:.3f}  ({minutes:.1f} min in all)")
print("rollout videos:", *info["video_paths"][:3], "..." if len(info["video_paths"]) > 3 else "", sep="\n  ")
PY
