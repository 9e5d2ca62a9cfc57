//! The state methods: how the object's k-point state is made from a frame (the paper's
//! Table I). One vocabulary for `clayform eval state --method`, `clayform shape --state`, the
//! dynamics models' training states and the closed loop's observers.

/// How a frame becomes the object's k-point state.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
#[cfg_attr(feature = "clap", derive(clap::ValueEnum))]
pub enum StateMethod {
    /// FPS of the plasticine voxels of the RGB-D occupancy pipeline (`occ_gt.npy`).
    #[cfg_attr(feature = "clap", value(name = "occ-gt", alias = "gt"))]
    OccGt,
    /// FPS of the occupancy network's plasticine, from the four upper RGB views alone.
    #[cfg_attr(feature = "clap", value(name = "occ-pred", alias = "pred"))]
    OccPred,
    /// RoboCraft's crop-based reconstruction from the four upper RGB-D views.
    Crop,
    /// RoboCraft's patch-based reconstruction (the crop state completed by the previous
    /// frame's).
    Patch,
    /// RoboCook's surface-based sampling from the four upper RGB-D views.
    Surface,
    /// FPS of the simulator's own occupancy (`occ_oracle.npy`) or particles: the floor that
    /// voxels and sampling set; in simulation only.
    Oracle,
}

impl StateMethod {
    /// Every method, in Table I's order.
    pub const ALL: [StateMethod; 6] = [
        StateMethod::OccGt,
        StateMethod::OccPred,
        StateMethod::Crop,
        StateMethod::Patch,
        StateMethod::Surface,
        StateMethod::Oracle,
    ];

    /// Its command-line name (`shape --state` also takes `gt` and `pred` for the first two).
    pub fn name(self) -> &'static str {
        match self {
            StateMethod::OccGt => "occ-gt",
            StateMethod::OccPred => "occ-pred",
            StateMethod::Crop => "crop",
            StateMethod::Patch => "patch",
            StateMethod::Surface => "surface",
            StateMethod::Oracle => "oracle",
        }
    }
}

impl std::fmt::Display for StateMethod {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}
