"""The quick start of docs/index.md: run from the project folder (about 10 s).

It prints docs/examples/quickstart.txt; tests/workbook/test_docs.py checks both.
"""

import numpy as np
from sklearn.model_selection import GridSearchCV, GroupKFold

import calib_lib

robot = calib_lib.load_robot("ur5")  # nominal DH, tool point at the flange
q0 = np.array([[0.0, -np.pi / 2, np.pi / 2, 0.0, np.pi / 2, 0.0]])  # rad
print("fk (m):", np.round(calib_lib.fk(robot, q0)[0], 6))

data = calib_lib.load_dataset("data/raw/ur5-jacobi2025")  # 1000 measured poses
s = data.poses  # q (N, 6) rad, xyz (N, 3) m in the tracker frame, group (N,)
Phi = calib_lib.regressor_matrix(data.robot, s.q)  # the paper's 40 FK regressors
search = GridSearchCV(
    calib_lib.MLSSVR(kernel="linear"),
    {"gamma": [2.0**5, 2.0**10, 2.0**15], "lam": [2.0**-10, 1.0]},
    cv=GroupKFold(n_splits=5),
    scoring="neg_mean_squared_error",
)
search.fit(Phi, s.xyz, groups=s.group)
rms = np.sqrt(-search.best_score_) * 1e6
print(f"MLS-SVR best {search.best_params_}, CV RMS per axis {rms:.1f} um")

train = s.group % 5 != 0  # hold out every fifth pose
model = calib_lib.fit("geometric", s.subset(train), data.robot)
error = np.linalg.norm(model.predict(s.q[~train]) - s.xyz[~train], axis=1)
print(
    f"geometric: {int(model.free.sum())} parameters, held-out mean 3D error "
    f"{error.mean() * 1e6:.1f} um on {len(error)} poses"
)
