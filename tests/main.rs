//! The one integration-test binary: a catalogue of cases with known answers.

mod support;

mod alloc;
mod bad_input;
mod blocks;
mod cli;
mod closed_loop;
mod drive_errors;
mod first_hour;
mod gpu;
mod linearise;
mod observer;
mod outcome;
mod params;
mod plant;
mod reference_observers;
mod refine;
mod report;
mod results;
mod sensitivity;
mod sensors;
mod shaders;
mod slurm;
mod study;
mod tr_identification;
mod working_point;
