"""`lead-hil report RUN.mcap`: one run's recording as an HTML page with PNG figures in the paper's style
(docs/report.md). Only hil/commands imports this part."""
