"""Grasp datasets rendered from the cell: domain-randomised scenes with geometric grasp labels.

`cell.dataset.labels` turns object poses and collision shapes into image grasp rectangles;
`cell.dataset.generate` renders scenes, writes them to disk and verifies labels by grasp trials
(CLI: ``python -m perception.make_dataset``). It lives in `cell` because it needs the simulator.
"""
