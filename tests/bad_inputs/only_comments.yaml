# nothing here yet

   
