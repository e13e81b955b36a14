# calib run as papermill calls, in order, from the project folder (docs/pipeline.md);
# ISO: an ISO 9283 test dataset (docs/iso9283.md), for 05 only
D=data/raw/sim-paper-seed0 OUT=reports/by-hand   # any dataset folder; the run folder
mkdir -p $OUT/notebooks
papermill notebooks/00_derive_kinematics.ipynb $OUT/notebooks/00_derive_kinematics.ipynb -p robot ur5
papermill notebooks/01_synchronize.ipynb $OUT/notebooks/01_synchronize.ipynb -p dataset $D -p output_dir $OUT
papermill notebooks/02_fit_mlssvr.ipynb $OUT/notebooks/02_fit_mlssvr.ipynb -p dataset $D -p output_dir $OUT
papermill notebooks/03_figures_table3.ipynb $OUT/notebooks/03_figures_table3.ipynb -p dataset $D -p output_dir $OUT
papermill notebooks/04_beyond_the_paper.ipynb $OUT/notebooks/04_beyond_the_paper.ipynb -p dataset $D -p output_dir $OUT
papermill notebooks/05_iso9283.ipynb $OUT/notebooks/05_iso9283.ipynb -p dataset $ISO -p output_dir $OUT -p model $OUT/models/geometric.json
