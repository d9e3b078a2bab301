//! The file source: a directory of PNG/JPEG frames in name order, optionally looping.

use std::path::{Path, PathBuf};

use image::GrayImage;

use crate::CameraError;

/// Iterates the frames of a directory as `(file name, grey frame)` results, in byte order of
/// the file names. Files are decoded lazily, one per `next()`. A file that cannot be read or
/// decoded yields an `Err` naming it and the iteration goes on with the next file (the
/// process logs the error and keeps running). With `looping`, the sequence restarts after the
/// last file; it ends anyway after a whole pass without one readable frame, so that a
/// directory of broken files cannot spin forever. The rate is the process's business.
#[derive(Debug)]
pub struct FileSource {
    files: Vec<PathBuf>,
    next: usize,
    looping: bool,
    good_in_pass: usize,
}

/// The file extensions read, compared case-insensitively.
pub const FRAME_EXTENSIONS: [&str; 3] = ["png", "jpg", "jpeg"];

impl FileSource {
    /// Lists `dir`'s PNG/JPEG files (not recursively). An unreadable directory or one without
    /// frames is an error.
    pub fn open(dir: &Path, looping: bool) -> Result<Self, CameraError> {
        let entries = std::fs::read_dir(dir).map_err(|e| CameraError::Source {
            name: dir.display().to_string(),
            message: e.to_string(),
        })?;
        let mut files: Vec<PathBuf> = entries
            .filter_map(Result::ok)
            .map(|e| e.path())
            .filter(|p| {
                p.extension()
                    .and_then(|x| x.to_str())
                    .is_some_and(|x| FRAME_EXTENSIONS.iter().any(|e| x.eq_ignore_ascii_case(e)))
            })
            .collect();
        files.sort();
        if files.is_empty() {
            return Err(CameraError::Source {
                name: dir.display().to_string(),
                message: "no .png/.jpg/.jpeg files".into(),
            });
        }
        Ok(FileSource {
            files,
            next: 0,
            looping,
            good_in_pass: 0,
        })
    }

    /// The frame files, in the order they are yielded.
    pub fn files(&self) -> &[PathBuf] {
        &self.files
    }
}

fn load_grey(path: &Path) -> Result<GrayImage, String> {
    let img = image::ImageReader::open(path)
        .map_err(|e| e.to_string())?
        .with_guessed_format()
        .map_err(|e| e.to_string())?
        .decode()
        .map_err(|e| e.to_string())?;
    Ok(img.to_luma8())
}

impl Iterator for FileSource {
    type Item = Result<(String, GrayImage), CameraError>;

    fn next(&mut self) -> Option<Self::Item> {
        if self.next >= self.files.len() {
            if !self.looping || self.good_in_pass == 0 {
                return None;
            }
            self.next = 0;
            self.good_in_pass = 0;
        }
        let path = self.files.get(self.next)?;
        self.next += 1;
        let name = path.file_name().map_or_else(
            || path.display().to_string(),
            |n| n.to_string_lossy().into_owned(),
        );
        Some(match load_grey(path) {
            Ok(img) => {
                self.good_in_pass += 1;
                Ok((name, img))
            }
            Err(message) => Err(CameraError::Source { name, message }),
        })
    }
}
