# The policies dvc.yaml trains, evaluates and compares (train@<p>, eval@<p>, the report's rows).
policies: [bc, act, diffusion, flow, vla]
# The ones its deploy stage also runs behind the policy server (deploy@<p>): vla, the one that
# reads instructions and chunks with RTC; benchmarks/deploy_latency.py compares them all.
deployed: [vla]
