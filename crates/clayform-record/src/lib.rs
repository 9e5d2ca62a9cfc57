//! Rerun recordings (`.rrd`, opened with `rerun FILE.rrd`) of a shaping run, written from plain
//! data ([`Recording`]): the caller turns its run into point clouds, camera views, segments,
//! finger poses and score values, and [`Recorder`] logs them. Behind the cargo feature `rerun`
//! (off by default: `re_sdk` is a large build); without it [`Recorder::create`] refuses in one
//! line, and this crate builds in seconds.
//!
//! Two timelines: `grip` (the [`Moment`]'s number: the grips made before it) and `time`
//! (seconds of the robot's motion, for the fingers). Entities are named by the caller; a
//! recorder logs every run under a prefix, so one file can hold several runs (`bench shape`:
//! one per goal).

use std::path::{Path, PathBuf};

/// A point cloud: positions (m), one radius (m) and one colour for all of them.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Cloud {
    /// Positions.
    pub points: Vec<[f32; 3]>,
    /// Radius of every point.
    pub radius: f32,
    /// sRGB colour of every point.
    pub colour: [u8; 3],
}

/// A camera: its pose (world from camera; camera x right, y down, z forward), pinhole and
/// colour image.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct View {
    /// Entity name (e.g. `cameras/top`); its image goes to `NAME/image`.
    pub name: String,
    /// Camera centre in the world (m).
    pub translation: [f32; 3],
    /// World-from-camera rotation as a quaternion, x y z w.
    pub rotation: [f32; 4],
    /// Focal lengths (px).
    pub focal: [f32; 2],
    /// Principal point (px), pixel centres at +0.5 (rerun's convention; OpenCV's are at 0).
    pub principal_point: [f32; 2],
    /// Image width and height (px).
    pub size: [u32; 2],
    /// The image, RGB, row-major (`3 · width · height` bytes).
    pub rgb: Vec<u8>,
}

/// A labelled segment (e.g. a grip between its closed fingers).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Segment {
    /// Ends (m).
    pub ends: [[f32; 3]; 2],
    /// Line radius (m).
    pub radius: f32,
    /// sRGB colour.
    pub colour: [u8; 3],
    /// Label shown beside it.
    pub label: String,
}

/// Capsules over time (the gripper's fingers): vertical capsules of one length and radius.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Capsules {
    /// Entity name.
    pub name: String,
    /// Length of each capsule's axis (m).
    pub length: f32,
    /// Radius (m).
    pub radius: f32,
    /// sRGB colour.
    pub colour: [u8; 3],
    /// Poses: seconds after the moment's `time`, and the lower end of each capsule's axis.
    pub poses: Vec<(f64, Vec<[f32; 3]>)>,
}

/// What is logged at one point of the `grip` timeline.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Moment {
    /// Its place on the `grip` timeline.
    pub grip: i64,
    /// Its place on the `time` timeline (s).
    pub time: f64,
    /// Cameras and their images.
    pub views: Vec<View>,
    /// Point clouds, by entity name.
    pub clouds: Vec<(String, Cloud)>,
    /// Scalar series' values, by entity name.
    pub scalars: Vec<(String, f64)>,
    /// Segments, by entity name.
    pub segments: Vec<(String, Segment)>,
    /// Capsules moving from this moment on (on the `time` timeline).
    pub capsules: Vec<Capsules>,
}

/// A run as rerun shows it: what stays (on no timeline) and its moments in order.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Recording {
    /// Static point clouds (e.g. the goal), by entity name.
    pub statics: Vec<(String, Cloud)>,
    /// The moments.
    pub moments: Vec<Moment>,
}

/// What went wrong, naming the file.
#[derive(Debug, thiserror::Error)]
pub enum RecordError {
    /// The file could not be made, written or renamed.
    #[error("{path}: {message}")]
    File {
        /// The file.
        path: PathBuf,
        /// Why.
        message: String,
    },
    /// This build has no writer.
    #[error("{0}: {NO_RERUN}")]
    Unavailable(PathBuf),
}

/// Shorthand.
pub type Result<T> = std::result::Result<T, RecordError>;

/// Why a build without the `rerun` feature refuses a recording.
pub const NO_RERUN: &str =
    "this build cannot write rerun recordings: build with `cargo build --release --features rerun`";

/// Whether this build writes recordings (the `rerun` feature).
pub const AVAILABLE: bool = cfg!(feature = "rerun");

fn file_error(path: &Path, e: impl std::fmt::Display) -> RecordError {
    RecordError::File {
        path: path.to_path_buf(),
        message: e.to_string(),
    }
}

/// An open recording: written to `FILE.rrd.partial`, renamed to `FILE.rrd` by [`finish`];
/// dropped unfinished (the run failed), the partial file is removed, so that no recording of
/// a run that did not finish looks complete.
///
/// [`finish`]: Recorder::finish
#[cfg_attr(not(feature = "rerun"), allow(dead_code))]
pub struct Recorder {
    path: PathBuf,
    partial: PathBuf,
    finished: bool,
    #[cfg(feature = "rerun")]
    stream: Option<re_sdk::RecordingStream>,
}

impl Recorder {
    /// Opens a recording of application `app` at `path` (which must end in `.rrd`); an
    /// earlier file of that name is removed first.
    pub fn create(path: &Path, app: &'static str) -> Result<Recorder> {
        if path.extension().and_then(|e| e.to_str()) != Some("rrd") {
            return Err(file_error(path, "a rerun recording's name ends in .rrd"));
        }
        let partial = path.with_extension("rrd.partial");
        #[cfg(not(feature = "rerun"))]
        {
            let _ = (app, partial);
            Err(RecordError::Unavailable(path.to_path_buf()))
        }
        #[cfg(feature = "rerun")]
        {
            if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
                std::fs::create_dir_all(dir).map_err(|e| file_error(dir, e))?;
            }
            // An earlier run's recording must not stand for this one until it finishes.
            if path.exists() {
                std::fs::remove_file(path).map_err(|e| file_error(path, e))?;
            }
            let stream = re_sdk::RecordingStreamBuilder::new(app)
                .save(&partial)
                .map_err(|e| file_error(&partial, e))?;
            Ok(Recorder {
                path: path.to_path_buf(),
                partial,
                finished: false,
                stream: Some(stream),
            })
        }
    }

    /// Logs `run` under `prefix` ("" for the root).
    #[cfg_attr(not(feature = "rerun"), allow(unused_variables))]
    pub fn log(&self, prefix: &str, run: &Recording) -> Result<()> {
        #[cfg(feature = "rerun")]
        if let Some(stream) = &self.stream {
            write::run(stream, prefix, run).map_err(|e| file_error(&self.partial, e))?;
        }
        Ok(())
    }

    /// Writes everything out and gives the file its name.
    pub fn finish(mut self) -> Result<PathBuf> {
        #[cfg(feature = "rerun")]
        if let Some(stream) = self.stream.take() {
            stream
                .flush_blocking()
                .map_err(|e| file_error(&self.partial, e))?;
        }
        std::fs::rename(&self.partial, &self.path).map_err(|e| file_error(&self.path, e))?;
        self.finished = true;
        Ok(self.path.clone())
    }

    /// Where the recording goes.
    pub fn path(&self) -> &Path {
        &self.path
    }
}

impl Drop for Recorder {
    fn drop(&mut self) {
        if !self.finished {
            // The sink closes the file first.
            #[cfg(feature = "rerun")]
            drop(self.stream.take());
            let _ = std::fs::remove_file(&self.partial);
        }
    }
}

/// Every entity of the recording at `path` and the timelines it was logged on (none: static),
/// read with rerun's own decoder.
#[cfg(feature = "rerun")]
pub fn entities(
    path: &Path,
) -> Result<std::collections::BTreeMap<String, std::collections::BTreeSet<String>>> {
    let file = std::io::BufReader::new(std::fs::File::open(path).map_err(|e| file_error(path, e))?);
    let mut out: std::collections::BTreeMap<String, std::collections::BTreeSet<String>> =
        Default::default();
    for msg in re_log_encoding::DecoderApp::decode_lazy(file) {
        if let re_sdk::log::LogMsg::ArrowMsg(_, arrow) = msg.map_err(|e| file_error(path, e))? {
            let chunk =
                re_sdk::log::Chunk::from_arrow_msg(&arrow).map_err(|e| file_error(path, e))?;
            out.entry(chunk.entity_path().to_string())
                .or_default()
                .extend(chunk.timelines().keys().map(|t| t.as_str().to_string()));
        }
    }
    Ok(out)
}

#[cfg(feature = "rerun")]
mod write {
    use super::{Capsules, Cloud, Recording, View};
    use re_sdk::RecordingStream;
    use re_sdk_types::archetypes::{
        Capsules3D, Image, LineStrips3D, Pinhole, Points3D, Scalars, Transform3D,
    };
    use re_sdk_types::components::Color;
    use re_sdk_types::datatypes::Quaternion;

    fn colour(c: [u8; 3]) -> Color {
        Color::from_rgb(c[0], c[1], c[2])
    }

    fn cloud(c: &Cloud) -> Points3D {
        Points3D::new(c.points.clone())
            .with_radii([c.radius])
            .with_colors([colour(c.colour)])
    }

    fn view(rec: &RecordingStream, name: &str, v: &View) -> re_sdk::RecordingStreamResult<()> {
        rec.log(
            name,
            &Transform3D::from_translation_rotation(
                v.translation,
                Quaternion::from_xyzw(v.rotation),
            ),
        )?;
        rec.log(
            name,
            &Pinhole::from_focal_length_and_resolution(
                v.focal,
                [v.size[0] as f32, v.size[1] as f32],
            )
            .with_principal_point(v.principal_point),
        )?;
        rec.log(
            format!("{name}/image"),
            &Image::from_rgb24(v.rgb.clone(), v.size),
        )
    }

    fn capsules(
        rec: &RecordingStream,
        name: &str,
        c: &Capsules,
        start: f64,
    ) -> re_sdk::RecordingStreamResult<()> {
        for (t, bases) in &c.poses {
            rec.set_duration_secs("time", start + t);
            rec.log(
                name,
                &Capsules3D::from_lengths_and_radii(
                    vec![c.length; bases.len()],
                    vec![c.radius; bases.len()],
                )
                .with_translations(bases.clone())
                .with_colors([colour(c.colour)]),
            )?;
        }
        Ok(())
    }

    pub(super) fn run(
        rec: &RecordingStream,
        prefix: &str,
        run: &Recording,
    ) -> re_sdk::RecordingStreamResult<()> {
        let path = |p: &str| {
            if prefix.is_empty() {
                p.to_string()
            } else {
                format!("{prefix}/{p}")
            }
        };
        for (name, c) in &run.statics {
            rec.log_static(path(name), &cloud(c))?;
        }
        for m in &run.moments {
            rec.set_time_sequence("grip", m.grip);
            rec.set_duration_secs("time", m.time);
            for v in &m.views {
                view(rec, &path(&v.name), v)?;
            }
            for (name, c) in &m.clouds {
                rec.log(path(name), &cloud(c))?;
            }
            for (name, v) in &m.scalars {
                rec.log(path(name), &Scalars::single(*v))?;
            }
            for (name, s) in &m.segments {
                rec.log(
                    path(name),
                    &LineStrips3D::new([s.ends])
                        .with_radii([s.radius])
                        .with_colors([colour(s.colour)])
                        .with_labels([s.label.clone()]),
                )?;
            }
            for c in &m.capsules {
                capsules(rec, &path(&c.name), c, m.time)?;
            }
        }
        Ok(())
    }
}
