pub mod runlog;
