//! The layout a recording opens on: sent by the tap at its start (rerun's blueprint, stored in
//! the `.rrd` beside the data and made the application's default), so that opening a run
//! shows the pipeline without any setup. The entity paths are the tap's (crate docs).
//!
//! | view | shows |
//! |---|---|
//! | camera | the image, the extracted contour and the tracked contacts over it (px) |
//! | object plane | the object's boundary, the planned contacts and the regrasp path (m) |
//! | forces | each contact's allocated force (normal, t1, t2) against each finger's measured force |
//! | phase portraits | each finger's velocity against its position, the last two seconds |
//! | task and verdicts | the controller's phase, the plant's verdict (0 free, 1 held, 2 slipping, 3 dropped) and the tracker's |

use re_sdk::blueprint::{
    Blueprint, BlueprintActivation, ContainerLike, Horizontal, Spatial2DView, TimeSeriesView,
    Vertical,
};
use re_sdk::RecordingStream;

/// Views in [`default_blueprint`].
pub const VIEWS: usize = 5;

/// Entity of the fingers' phase portraits (one strip per finger: position mm, velocity mm/s).
pub const PHASE_PORTRAIT: &str = "plant/phase_portrait";

/// The default layout.
pub fn default_blueprint() -> Blueprint {
    let camera: ContainerLike = Spatial2DView::new("camera")
        .with_origin("/camera/image")
        .into();
    let object: ContainerLike = Spatial2DView::new("object plane")
        .with_origin("/object")
        .into();
    let forces: ContainerLike = TimeSeriesView::new("forces: allocated vs measured (N)")
        .with_contents(["+ /force/contacts_n/**", "+ /plant/force_n/**"])
        .into();
    let portraits: ContainerLike = Spatial2DView::new("phase portraits (mm, mm/s)")
        .with_origin(format!("/{PHASE_PORTRAIT}"))
        .into();
    let task: ContainerLike = TimeSeriesView::new("task phase and verdicts")
        .with_contents(["+ /control/phase", "+ /verdict/**"])
        .into();
    Blueprint::new(Horizontal::new([
        Vertical::new([camera, object]).into(),
        Vertical::new([forces, portraits, task]).into(),
    ]))
}

/// Sends [`default_blueprint`] to `rec`, active and the application's default.
pub fn send(rec: &RecordingStream) -> re_sdk::RecordingStreamResult<()> {
    default_blueprint().send(
        rec,
        BlueprintActivation {
            make_active: true,
            make_default: true,
        },
    )
}
