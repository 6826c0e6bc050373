# Every percentage the README and the hand-written docs pages quote, with the committed file it comes
# from. `robo docs --check` (and tests/docs/test_site.py) fail when a quote and its file disagree, and
# when a page quotes a percentage listed nowhere here. Generated pages (docs/results/, docs/reference/)
# take their figures from the files themselves; the experiment notes mark each row's figures
# committed or not.
quotes:
  - {file: README.md, quote: "bc succeeds in 26% of 50 episodes", source: reports/report/metrics.json, key: bc.success_rate}
  - {file: README.md, quote: "diffusion in 100%", source: reports/report/metrics.json, key: diffusion.success_rate}
  - {file: README.md, quote: "flow in 96%", source: reports/report/metrics.json, key: flow.success_rate}
  - {file: README.md, quote: "passes the post on the instructed side in 100%", source: reports/report/metrics.json, key: vla.instruction_following_rate}
  - {file: docs/stages/edit.md, quote: "1.83 s, 2.4% of the 75.7 s", source: reports/edit/cpu.json, key: delete_share_of_record}
# figures of others, cited as such
cited:
  - {file: docs/notes/outside.md, quote: "the ACT paper reports 86%", where: "Zhao et al. 2023, Learning Fine-Grained Bimanual Manipulation with Low-Cost Hardware, table of simulated tasks"}
  - {file: docs/notes/outside.md, quote: "ACT checkpoint 87.6%", where: "LeRobot's published ACT checkpoint for sim transfer-cube, its model card"}
# percentages that are words, not figures
terms: ["95% interval", "95% Wilson interval", "0% by construction"]
