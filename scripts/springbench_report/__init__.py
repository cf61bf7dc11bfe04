"""springbench's report, the code of scripts/report.py (its command line and its documentation):

    common       the paper's table layout, the backends' order and labels, number and markdown formats
    files        reading the sweep files and the paper's CSV, the statistics checked
    tables       Tables 1-3, bandwidth, roofline, render paths, renderers, thread scaling, every run
    plots        the PNG plots
    gpu_scaling  cuda_multi's strong and weak scaling over GPUs: its table, targets and plot
    snapshots    the runs' final frames beside the report
    reading      the reading: statements of measured facts
    environment  each sweep's host, GPU, GL, compiler, commit and timers
    cli          the command line and REPORT.md, section by section
"""
