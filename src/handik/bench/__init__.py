"""What ``handik bench`` and ``handik fit-demo`` measure: IK recovery trials, the paper's PCA
update timing (Table 1), tracking speed."""
