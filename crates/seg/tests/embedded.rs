//! The shipped weights load and label a frame of the simulated camera sensibly: the frame in
//! `tests/data/frame` was rendered by `evade sim dataset` (see tests/data/README.md) and was
//! not among the training frames.

use std::path::Path;

use evade_seg::Segmenter;
use evade_seg::eval::Confusion;
use evade_seg::image::{read_depth, read_labelled};

fn frame_dir() -> &'static Path {
    Path::new(concat!(env!("CARGO_MANIFEST_DIR"), "/tests/data/frame"))
}

#[test]
fn embedded_weights_label_a_held_out_frame() {
    let seg = Segmenter::embedded().expect("shipped weights load");
    // What `ModelConfig::shipped` (and so the CLI's defaults) documents.
    assert_eq!(seg.config(), &evade_seg::model::ModelConfig::shipped());
    let img = read_labelled(frame_dir()).expect("test frame");
    let depth = read_depth(frame_dir(), img.rgb.width, img.rgb.height).expect("test depth");
    let pred = seg
        .predict_rgbd(img.rgb.width, img.rgb.height, &img.rgb.data, Some(&depth))
        .expect("prediction");
    assert_eq!(pred.len(), img.rgb.width * img.rgb.height);
    let mut m = Confusion::new(8);
    m.add(&img.labels, &pred).expect("label ids in range");
    let r = m.report();
    assert!(
        r.global_accuracy > 0.99,
        "pixel accuracy {}",
        r.global_accuracy
    );
    assert!(r.mean_iou > 0.85, "mean IoU {}", r.mean_iou);
    // Every class in view is found, and mostly where it is: IoU, not recall alone, which
    // weights that paint a rare class over its neighbours would pass.
    for c in &r.classes {
        if c.pixels > 200 {
            let iou = c.iou.unwrap_or(0.0);
            assert!(iou > 0.5, "class {} IoU {iou}", c.name);
        }
    }
}

#[test]
fn predict_rejects_a_buffer_of_the_wrong_size() {
    let seg = Segmenter::embedded().expect("shipped weights load");
    assert!(seg.predict(10, 10, &[0; 299]).is_err());
    assert!(seg.predict(0, 10, &[]).is_err());
    let rgb = [0; 300];
    assert!(seg.predict_rgbd(10, 10, &rgb, Some(&[1.0; 99])).is_err());
    if seg.needs_depth() {
        let e = seg
            .predict(10, 10, &rgb)
            .expect_err("a depth network needs depth");
        assert!(e.to_string().contains("depth"), "{e}");
        assert!(seg.predict_rgbd(10, 10, &rgb, Some(&[1.0; 100])).is_ok());
    }
}

#[test]
fn garbage_weights_are_an_error_not_a_panic() {
    assert!(Segmenter::from_bytes(b"", "empty").is_err());
    assert!(Segmenter::from_bytes(&[0xff; 64], "noise").is_err());
    let shipped = evade_seg::segmenter::EMBEDDED_WEIGHTS;
    assert!(Segmenter::from_bytes(&shipped[..shipped.len() / 2], "truncated").is_err());
}
