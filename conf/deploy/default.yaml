action: serve
host: 127.0.0.1
port: 8000
token_env: ROBO_DEPLOY_TOKEN   # the shared secret comes from this variable (or token_file), never from here
token_file: null
tls_cert_file: null            # serve over wss:// with this certificate and key (PEM)
tls_key_file: null
tls_ca_file: null              # run: connect over wss://, trusting this CA bundle
max_frame_mb: 16.0
max_connections: 16
workers: 1                    # serve: inference processes (a CPU server for several robots: its cores)
max_instruction_chars: 1000
mode: async
chunk_threshold: 0.5
similarity: 0.01
aggregate: weighted_average
rtc: false
rtc_guidance: estimate
deadline_ms: 1000.0
instruction: null
episodes: 2
seed: 300000
extra_latency_ms: 0.0
latencies_ms: [300.0]        # the pipeline's check, per policy; benchmarks/deploy_latency.py runs 0, 100, 300, 600
modes: [sync, async, async_rtc]
episode_seconds: 10.0        # sync at 300 ms waits about half the time: more than obstacle's 4 s
