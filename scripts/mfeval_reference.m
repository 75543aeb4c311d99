function mfeval_reference(mfeval_dir, tir_file, inputs_csv, use_mode, out_csv)
% MFEVAL_REFERENCE  Reference outputs of MFeval 4.3.1 for a table of inputs (GNU Octave).
%
%   mfeval_reference(MFEVAL_DIR, TIR_FILE, INPUTS_CSV, USE_MODE, OUT_CSV)
%
% MFEVAL_DIR is the folder that holds MFeval's "+mfeval" package (Solver.m, readTIR.m), obtained
% separately; nothing of MFeval is part of this project. INPUTS_CSV has one header line and the
% columns Fz,kappa,alpha,gamma,phit,Vx,P. Every row is evaluated in its own Solver call, so that a
% row's result never depends on the other rows (MFeval's rolling-radius loop stops a whole batch at
% the first converged row). OUT_CSV receives MFeval's 30 output columns, printed with %.17g
% (17 significant digits read back to the same double).
%
% MFeval is put on the path with the two Octave shims of mfeval_setup.m.

  shim = mfeval_setup(mfeval_dir);

  params = mfeval.readTIR(tir_file);
  solver = mfeval.Solver;
  inputs = dlmread(inputs_csv, ',', 1, 0);
  n = rows(inputs);
  out = zeros(n, 30);
  for i = 1:n
    out(i, :) = solver.fullSteadyState(params, inputs(i, :), use_mode);
  end

  names = {'Fx','Fy','Fz','Mx','My','Mz','kappa','alpha','gamma','phit','Vx','P','Re','rho', ...
           '2a','t','mux','muy','omega','Rl','2b','Mzr','Cx','Cy','Cz','Kya','sigmax','sigmay', ...
           'instKya','Kxk'};
  fid = fopen(out_csv, 'w');
  fprintf(fid, '%s\n', strjoin(names, ','));
  for i = 1:n
    fprintf(fid, '%s\n', strjoin(arrayfun(@(v) sprintf('%.17g', v), out(i, :), 'UniformOutput', false), ','));
  end
  fclose(fid);
  rmpath(shim);
  confirm_recursive_rmdir(false);
  rmdir(shim, 's');
end
