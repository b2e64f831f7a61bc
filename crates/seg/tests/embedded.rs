//! The shipped weights load and label a frame of the simulated camera sensibly: the frame in
//! `tests/data/frame` was rendered by `evade sim dataset` (see tests/data/README.md) and was
//! not among the training frames.

use std::path::Path;

use evade_seg::Segmenter;
use evade_seg::eval::Confusion;
use evade_seg::image::read_labelled_rgbd;

fn frame_dir() -> &'static Path {
    Path::new(concat!(env!("CARGO_MANIFEST_DIR"), "/tests/data/frame"))
}

#[test]
fn embedded_weights_label_a_held_out_frame() {
    let seg = Segmenter::embedded().expect("shipped weights load");
    // What `ModelConfig::shipped` (and so the CLI's defaults) documents.
    assert_eq!(seg.config(), &evade_seg::model::ModelConfig::shipped());
    let (img, depth) = read_labelled_rgbd(frame_dir()).expect("test frame");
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

/// The shipped refiner belongs to the shipped network: it loads onto it, not onto another
/// network, and on the test frame it gets at least as many pixels right as the upsampling.
#[test]
fn the_shipped_refiner_fits_the_shipped_network_only() {
    let seg = Segmenter::embedded().expect("shipped weights load");
    let refiner = seg
        .refiner()
        .expect("the shipped segmenter refines")
        .clone();
    assert_eq!(
        Some(refiner.network()),
        seg.network_fingerprint(),
        "trained for the shipped network"
    );
    // Calibrated for the recall of the base and of obj2 (`evade seg calibrate-refiner`; obj2
    // reached it at offset 0), no other class moved.
    let offsets = refiner.class_offsets();
    assert!(offsets[3] > 0.0, "{offsets:?}");
    assert!(
        offsets
            .iter()
            .enumerate()
            .all(|(c, &o)| matches!(c, 2 | 3) || o == 0.0),
        "{offsets:?}"
    );
    // The same network stored as another file (another fingerprint) refuses it.
    let file = evade_seg::weights::parse(evade_seg::segmenter::EMBEDDED_WEIGHTS, "shipped")
        .expect("shipped weights parse");
    let mut extra = file.metadata.clone();
    extra.insert("note".into(), "re-saved".into());
    let bytes =
        evade_seg::weights::serialize(&file.tensors, &file.config, &extra, candle_core::DType::F16)
            .expect("serialise");
    let other = Segmenter::from_bytes(&bytes, "re-saved").expect("re-saved network loads");
    let e = other
        .with_refiner(Some(refiner.clone()))
        .expect_err("another network");
    assert!(e.to_string().contains("trained for"), "{e}");
    let (img, depth) = read_labelled_rgbd(frame_dir()).expect("test frame");
    let (w, h) = (img.rgb.width, img.rgb.height);
    let right = |s: &Segmenter| {
        let pred = s.predict_rgbd(w, h, &img.rgb.data, Some(&depth)).unwrap();
        pred.iter().zip(&img.labels).filter(|(p, t)| p == t).count()
    };
    let plain = Segmenter::embedded_network().unwrap();
    let (with, without) = (right(&seg), right(&plain));
    assert!(
        with >= without,
        "refined {with} pixels right, unrefined {without}"
    );
}
