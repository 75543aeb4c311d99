"""Offline report: a bag in, ``report.html`` + ``results.csv`` + ``summary.json`` + ``results_bag/`` out.

``analysis`` runs the pipeline on a bag and finds the laps, ``figures`` draws (matplotlib, Agg),
``html`` lays the page out, ``outputs`` writes the files, ``cli`` is ``bag_to_report``.
"""
