//! Occupancy scores (SurroundOcc's convention): per-class IoU = TP / (TP + FP + FN), geometric
//! IoU of occupied vs empty, mIoU over the non-empty classes present.

use serde::Serialize;

/// Scores of one frame; a class absent from both grids has no IoU.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize)]
pub struct FrameScores {
    /// Plasticine IoU.
    pub plasticine: Option<f64>,
    /// Gripper IoU.
    pub gripper: Option<f64>,
    /// Plane IoU.
    pub plane: Option<f64>,
    /// Occupied-vs-empty IoU.
    pub geometric: Option<f64>,
    /// Mean of the class IoUs present.
    pub miou: Option<f64>,
}

fn iou(pred: &[u8], truth: &[u8], is: impl Fn(u8) -> bool) -> Option<f64> {
    let (mut tp, mut fp, mut fne) = (0usize, 0usize, 0usize);
    for (&p, &t) in pred.iter().zip(truth) {
        if t == 255 {
            continue;
        }
        match (is(p), is(t)) {
            (true, true) => tp += 1,
            (true, false) => fp += 1,
            (false, true) => fne += 1,
            _ => {}
        }
    }
    let d = tp + fp + fne;
    (d > 0).then(|| tp as f64 / d as f64)
}

/// Scores `pred` against `truth` (same grid, classes 0–3; 255 in truth is ignored).
pub fn score(pred: &[u8], truth: &[u8]) -> FrameScores {
    assert_eq!(pred.len(), truth.len());
    let plasticine = iou(pred, truth, |c| c == 1);
    let gripper = iou(pred, truth, |c| c == 2);
    let plane = iou(pred, truth, |c| c == 3);
    let present: Vec<f64> = [plasticine, gripper, plane].into_iter().flatten().collect();
    FrameScores {
        plasticine,
        gripper,
        plane,
        geometric: iou(pred, truth, |c| c != 0),
        miou: (!present.is_empty()).then(|| present.iter().sum::<f64>() / present.len() as f64),
    }
}

/// Mean and worst of a score over frames.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct Summary {
    /// Mean over the frames where it is defined.
    pub mean: Option<f64>,
    /// Smallest.
    pub worst: Option<f64>,
    /// Frames where it is defined.
    pub frames: usize,
}

/// Mean and worst of the defined values.
pub fn summarise(values: impl Iterator<Item = Option<f64>>) -> Summary {
    let v: Vec<f64> = values.flatten().collect();
    Summary {
        mean: (!v.is_empty()).then(|| v.iter().sum::<f64>() / v.len() as f64),
        worst: v.iter().copied().reduce(f64::min),
        frames: v.len(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn counts() {
        let truth = [0, 1, 1, 1, 2, 3, 255];
        let pred = [1, 1, 1, 0, 2, 3, 2];
        let s = score(&pred, &truth);
        assert_eq!(s.plasticine, Some(2.0 / 4.0));
        assert_eq!(s.gripper, Some(1.0));
        assert_eq!(s.plane, Some(1.0));
        // Occupied: truth {1,2,3,4,5}, pred {0,1,2,4,5}: tp 4, fp 1, fn 1.
        assert_eq!(s.geometric, Some(4.0 / 6.0));
        assert_eq!(s.miou, Some((0.5 + 1.0 + 1.0) / 3.0));
        let none = score(&[0, 1], &[0, 1]);
        assert_eq!(none.gripper, None);
        let m = summarise([Some(0.5), None, Some(0.9)].into_iter());
        assert_eq!((m.mean, m.worst, m.frames), (Some(0.7), Some(0.5), 2));
    }
}
